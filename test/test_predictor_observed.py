# Copyright 2026 tp_promp_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The predictor's observed gripper without rclpy: motion start and rest, refusals, rate, budget.

Also the re-estimation and the remaining Path it gives (nodes/observed.py, prediction.py).
"""

from msg_adapters.arrays import path_to_arrays
from msg_adapters.ros import ellipsoid_phases
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.observe import calibrate_observation, Observation
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.realistic import realistic_split
from tp_promp_ros.nodes.inputs import TimedPoint
from tp_promp_ros.nodes.observed import Follower, MAX_DUTY, MAX_SAMPLES, onset
from tp_promp_ros.nodes.parameters import PREDICTION_BUDGET_S, PREDICTOR
from tp_promp_ros.nodes.prediction import observed_step, outputs, predicted_modes
from tp_promp_ros.nodes.scene import BadPose, ObjectPose, Scene, Settings

S = 1_000_000_000  # ns
#: observed_rest_time 0.3 s (default 1 s): the rests below are shorter
SETTINGS = Settings.of({n: s.default for n, s in PREDICTOR.items()}).changed(
    {'observed_rest_time': 0.3})
Q = np.array([0.0, 0.0, 0.0, 1.0])


def pose(t, x, y=0.0):
    """Return the gripper at (x, y, 0) m, stamped and received at t s."""
    return ObjectPose.of(RigidTransform.from_pose([x, y, 0.0], Q), Q, round(t * S), round(t * S))


def scene_of(*poses):
    """Return a Scene that took these poses of object 'a', in order."""
    scene = Scene()
    for p in poses:
        scene.take('a', p)
    return scene


def observation(model, phase=0.5, duration=2.0):
    """Return an Observation of ``model`` at ``phase`` (what a stand-in model's observe gives)."""
    return Observation(model, phase, duration, np.ones(1), np.array([phase]), None,
                       lambda: 0.0)


def feed(follower, samples):
    """Feed (t, x) samples; return the events (index, event) that happened."""
    return [(i, e) for i, (t, x) in enumerate(samples)
            if (e := follower.add(pose(t, x), SETTINGS)) is not None]


def test_motion_starts_beyond_the_threshold_from_the_last_sample_still_at_rest():
    f = Follower()
    # at rest with 3 mm jitter (threshold 10 mm), then away at 0.1 m/s from t = 1 s
    rest = [(0.1 * i, 0.003 * (-1) ** i) for i in range(10)]
    motion = [(1.0 + 0.1 * i, 0.01 * i) for i in range(1, 3)]
    events = feed(f, rest + motion)
    # the rest position: the oldest pose of the last observed_rest_time 0.3 s; at t = 1.1 s
    # that of t = 0.8 s (x 0.003), 0.007 m off, not beyond; at t = 1.2 s that of t = 0.9 s
    # (x -0.003), 0.023 m off
    assert events == [(11, 'started')] and f.moving
    # the start: the newest earlier sample within 5 mm of the rest position, t = 0.9 s itself
    # (t = 1.1 s, x 0.01, is 13 mm off)
    times, states = f.times_states()
    assert f.samples[0].stamp_ns == round(0.9 * S)
    assert np.allclose(times, [0.0, 0.2, 0.3]) and states.shape == (3, 7)
    assert np.allclose(states[:, 0], [-0.003, 0.01, 0.02]) and np.allclose(states[:, 3:], Q)
    feed(f, [(1.6, 0.06)])
    assert len(f.samples) == 4 and f.times_states()[0][-1] == pytest.approx(0.7)


def test_a_rest_that_crept_starts_its_motion_from_where_it_crept_to():
    f = Follower()
    # at rest at 0 for 2 s, nudged 7 mm (within the 10 mm threshold), held 1 s, then away
    rest = [(0.01 * i, 0.0 if i < 200 else 0.007) for i in range(300)]
    events = feed(f, rest + [(3.0 + 0.01 * i, 0.007 + 0.006 * i) for i in range(1, 4)])
    assert events == [(301, 'started')]  # 12 mm from the crept rest (6 mm: not yet)
    # from the last pose at the crept rest, not from the rest's first (3 s before)
    assert f.samples[0].stamp_ns == round(2.99 * S) and f.samples[0].position[0] == 0.007


def test_at_rest_only_the_last_rest_time_is_kept():
    f = Follower()
    assert feed(f, [(0.01 * i, 0.0) for i in range(200)]) == []
    kept = [s.stamp_ns / S for s in f.samples]
    assert kept[0] == pytest.approx(1.99 - 0.3) and kept[-1] == 1.99 and len(kept) == 31


def test_the_motion_rests_again_after_rest_time_within_the_threshold():
    f = Follower()
    feed(f, [(0.0, 0.0), (0.1, 0.05), (0.2, 0.1)])
    assert f.moving
    # still within 10 mm of 0.1 from t = 0.2 s: resting once 0.3 s of stamps are that still
    events = feed(f, [(0.2 + 0.05 * i, 0.1 + 0.001 * i) for i in range(1, 8)])
    assert events == [(5, 'rested')] and not f.moving
    # the rest from t = 0.5 s on (then 0.55 s at rest)
    assert [s.stamp_ns for s in f.samples] == [round(0.5 * S), round(0.55 * S)]
    # the new rest: the next motion starts from it
    assert feed(f, [(0.6, 0.11), (0.7, 0.2)]) == [(1, 'started')]


def test_a_motion_that_never_rests_keeps_bounded_samples_from_its_start_to_the_newest():
    f = Follower()
    feed(f, [(0.01 * i, 0.001 * i) for i in range(3 * MAX_SAMPLES)])  # 0.1 m/s for 30 s
    assert f.moving and len(f.samples) <= MAX_SAMPLES
    times, _ = f.times_states()
    start = f.samples[0].stamp_ns / S
    assert start == pytest.approx(0.05) and times[-1] == pytest.approx(29.99 - start)
    # still even in time: 40 ms apart after two halvings, the newest 10 - 40 ms after the last
    assert np.allclose(np.diff(times)[:-1], 0.04) and 0.01 - 1e-9 <= np.diff(times)[-1] <= 0.04


def test_jumps_and_stamps_out_of_order_are_refused_and_change_nothing():
    f = Follower()
    feed(f, [(0.0, 0.0), (0.1, 0.05)])
    before = list(f.samples)
    with pytest.raises(BadPose, match=r'gripper: moved at 10.00 m/s since the previous pose, '
                                      r'over observed_max_speed 5.0 m/s; ignored') as jump:
        f.add(pose(0.2, 1.05), SETTINGS)
    assert jump.value.kind == 'jump'
    with pytest.raises(BadPose, match=r'stamp -0.050 s from the previous one, before it'):
        f.add(pose(0.05, 0.05), SETTINGS)
    assert f.samples == before and f.moving
    # a slower move after a gap is no jump (slower from the last kept pose than from the jump)
    assert f.add(pose(1.0, -1.0), SETTINGS) is None and len(f.samples) == 3
    # a stamp 0.3 s or more back (a replay restarting) starts over
    assert f.add(pose(0.5, 0.0), SETTINGS) == 'restarted (a stamp 0.50 s back)'
    assert not f.moving and [s.stamp_ns for s in f.samples] == [] and f.scene is None
    assert f.add(pose(0.6, 0.0), SETTINGS) is None and len(f.samples) == 1


def test_poses_stamped_alike_are_one_sample_their_mean_as_the_bag_reader_merges_them():
    f = Follower()
    feed(f, [(0.0, 0.0), (0.1, 0.05)])
    # the same stamp, and one 0.5 ms before it (STAMP_TOLERANCE 1 ms): one sample, the mean
    assert f.add(pose(0.1, 0.07), SETTINGS) is None
    assert f.add(pose(0.0995, 0.09, 0.03), SETTINGS) is None
    assert [s.stamp_ns for s in f.samples] == [0, round(0.1 * S)]
    assert np.allclose(f.samples[-1].position, [0.07, 0.01, 0.0])
    assert np.allclose(f.samples[-1].quaternion, Q)
    # a jump from the sample before is refused, the mean kept
    with pytest.raises(BadPose, match=r'moved at 50.00 m/s since the pose before the one it '
                                      r'shares a stamp with'):
        f.add(pose(0.1, 5.0), SETTINGS)
    assert np.allclose(f.samples[-1].position, [0.07, 0.01, 0.0])
    # the next stamp is a sample of its own, and its repeat merges into it alone
    feed(f, [(0.2, 0.1), (0.2, 0.12)])
    assert len(f.samples) == 3 and np.allclose(f.samples[-1].position, [0.11, 0.0, 0.0])
    assert np.allclose(f.samples[-2].position, [0.07, 0.01, 0.0])


def refused(follower, samples):
    """Feed (t, x) samples; return the indices of those refused as jumps."""
    out = []
    for i, (t, x) in enumerate(samples):
        try:
            follower.add(pose(t, x), SETTINGS)
        except BadPose as exc:
            assert exc.kind == 'jump'
            out.append(i)
    return out


def test_a_short_glitch_is_refused_and_the_motion_goes_on():
    f = Follower()
    feed(f, [(0.1 * i, 0.05 * i) for i in range(4)])  # moving at 0.5 m/s
    # two poses 2 m off, agreeing with each other, then the motion where it was heading
    assert refused(f, [(0.4, 2.2), (0.5, 2.25), (0.6, 0.3)]) == [0, 1]
    assert f.moving and f.jumped is None
    assert np.allclose(f.times_states()[1][:, 0], [0.0, 0.05, 0.1, 0.15, 0.3])


def test_a_glitch_stays_refused_as_the_time_since_the_last_kept_pose_grows():
    f = Follower()
    feed(f, [(0.02 * i, 0.01 * i) for i in range(6)])  # moving at 0.5 m/s, the last at 0.1 s
    # 0.2 m off for 0.1 s: from the last kept pose 10.5, 5.5, then 3.8, 3.0, 2.5 m/s as the
    # gap grows (no jump from it), but 0.5 m/s from the newest refused one
    messages = []
    for t, x in [(0.1 + 0.02 * i, 0.25 + 0.01 * i) for i in range(1, 6)]:
        with pytest.raises(BadPose) as refusal:
            f.add(pose(t, x), SETTINGS)
        messages.append(str(refusal.value))
    assert all(m.startswith('gripper: moved at') for m in messages[:2])
    assert messages[2:] == [
        f'gripper: continues the poses refused as jumps (0.50 m/s from the newest, {kept} m/s '
        'from the previous kept pose); ignored' for kept in ('3.83', '3.00', '2.50')]
    # then back on the motion: 9.5 m/s from the refused poses, 0.5 from the kept one
    assert feed(f, [(0.22, 0.11), (0.24, 0.12)]) == [] and f.moving and f.jumped is None
    assert np.allclose(f.times_states()[1][-3:, 0], [0.05, 0.11, 0.12])


def test_a_stamp_observed_rest_time_back_starts_over_and_a_frozen_one_is_refused():
    f = Follower()
    feed(f, [(1.0 + 0.1 * i, 0.0) for i in range(3)])
    assert f.add(pose(0.9, 0.0), SETTINGS) == 'restarted (a stamp 0.30 s back)'  # 0.3 s: or more
    # stamped alike over more than observed_rest_time of the node clock: not a repeat, refused
    # (a publisher that leaves header.stamp 0), the samples no longer growing
    f = Follower()
    for k in range(20):
        received = round(0.05 * k * S)
        try:
            f.add(ObjectPose.of(RigidTransform.from_pose([0.001 * k, 0.0, 0.0], Q), Q, 0,
                                received), SETTINGS)
        except BadPose as exc:
            assert k == 7 and exc.kind == 'stamp' and str(exc) == (
                'gripper: 8 poses over 0.35 s of the node clock share one stamp (is header.stamp '
                'set?); ignored')
            break
    else:
        pytest.fail('a frozen stamp was never refused')
    assert len(f.samples) == 1 and len(f.run) == 7


def test_jumps_that_agree_for_rest_time_start_over_where_they_lead():
    f = Follower()
    f.add(pose(0.0, 100.0), SETTINGS)  # a first pose 100 m off: every later one jumps from it
    track = [(0.1 * i, 0.001 * i) for i in range(1, 10)]
    # refused for observed_rest_time 0.3 s of stamps (0.1 .. 0.4 s), then the follower starts
    # over at rest at the newest of them
    assert refused(f, track[:3]) == [0, 1, 2]
    assert f.add(pose(*track[3]), SETTINGS) == (
        'restarted where the poses refused as jumps agreed for observed_rest_time 0.3 s')
    assert not f.moving and [s.stamp_ns for s in f.samples] == [round(0.4 * S)]
    assert f.scene is None and f.jumped is None
    # and follows from there: a motion starts 10 mm from that rest
    assert feed(f, [(0.5, 0.005), (0.6, 0.016)]) == [(1, 'started')]
    # jumps that do not agree with each other never start over
    f = Follower()
    f.add(pose(0.0, 0.0), SETTINGS)
    assert refused(f, [(0.1 * i, 10.0 * (-1) ** i) for i in range(1, 16)]) == list(range(15))
    assert [s.stamp_ns for s in f.samples] == [0]


def test_re_estimation_is_rate_limited_and_waits_twice_a_cost_over_the_budget(monkeypatch):
    f = Follower()
    assert not f.due(0, SETTINGS)  # no motion
    feed(f, [(0.0, 0.0), (0.1, 0.05)])
    clock = iter([10.0, 10.002, 20.0, 20.2])
    monkeypatch.setattr('tp_promp_ros.nodes.observed.time.perf_counter', lambda: next(clock))
    monkeypatch.setattr('tp_promp_ros.nodes.observed.onset', lambda model, scene, d: 0.0)

    class Model:
        summary: dict = {}

        def observe(self, transforms, times, states, ended):
            return observation(self)

    assert f.due(S, SETTINGS)  # node time 1 s
    f.observe(Model(), {}, S)
    assert f.spent() is None and f.cost_s == pytest.approx(0.002)
    # 10 Hz: 0.1 s of the node clock
    assert not f.due(S + S // 10 - 1, SETTINGS) and f.due(S + S // 10, SETTINGS)
    f.observe(Model(), {}, 2 * S)
    assert f.spent() == ('an observed update took 200 ms, over the 50 ms budget: the next waits '
                         '400 ms at least')
    assert MAX_DUTY == 0.5 and 0.2 > PREDICTION_BUDGET_S
    wait = 2 * S + round(0.4 * S)
    assert not f.due(wait - 1, SETTINGS) and f.due(wait, SETTINGS)


def test_the_modes_ends_and_onset_are_made_once_per_motion_and_model(monkeypatch):
    import tp_promp_ros.nodes.observed as observed
    made, onsets = [], []
    monkeypatch.setattr(observed, 'modes_ended', lambda model, scene: made.append(scene) or model)
    monkeypatch.setattr(observed, 'onset', lambda model, scene, d: onsets.append(d) or 0.0)

    class Model:
        def observe(self, scene, times, states, ended):
            return observation(ended)

    f, model, other = Follower(), Model(), Model()
    feed(f, [(0.0, 0.0), (0.1, 0.05)])
    scene = {'a': pose(0.0, 0.5)}
    assert f.observe(model, scene, 0).model is model and f.observe(model, scene, 0).model is model
    assert len(made) == 1 and made[0] == {'a': scene['a'].transform}
    assert f.observe(other, scene, 0).model is other and len(made) == 2  # a new model
    f.stop()
    # a new motion, once the gripper has rested for observed_rest_time 0.3 s
    assert feed(f, [(0.2, 0.05), (0.45, 0.05), (0.5, 0.1)]) == [(2, 'started')]
    f.observe(other, scene, 0)
    assert len(made) == 3  # a new motion
    # from the last sample within half observed_motion_threshold of the rest
    assert onsets == [SETTINGS.observed_motion_threshold / 2] * 3


def test_before_a_sim_clock_nothing_is_re_estimated_and_its_samples_count_from_the_clock():
    f = Follower()
    # a use_sim_time node before its first /clock: every pose received at node time 0
    for t, x in [(1000.0, 0.0), (1000.1, 0.05), (1000.2, 0.1)]:
        f.add(ObjectPose.of(RigidTransform.from_pose([x, 0.0, 0.0], Q), Q, round(t * S), 0),
              SETTINGS)
    assert f.moving and not f.due(0, SETTINGS)  # no time to stamp the rest of it from
    clock = round(1000.25 * S)  # the first /clock
    f.tick(clock)
    assert [s.received_ns for s in f.samples] == [clock] * len(f.samples)
    assert f.due(clock, SETTINGS)
    assert f.left(scene_of(pose(0.2, 0.5)), clock + S // 2, SETTINGS) is None  # not silent
    f.tick(clock + S)  # samples received on the clock keep their time
    assert [s.received_ns for s in f.samples] == [clock] * len(f.samples)


def test_an_object_moving_or_the_gripper_going_silent_ends_the_followed_motion():
    f = Follower()
    feed(f, [(0.0, 0.0), (0.1, 0.05)])
    f.scene = {'a': pose(0.0, 0.5)}
    now = round(0.2 * S)
    assert f.left(scene_of(pose(0.1, 0.5009)), now, SETTINGS) is None  # 0.9 mm < min_motion
    assert f.moving
    assert f.left(scene_of(pose(0.2, 0.502)), now, SETTINGS) == (
        'a moved 0.0020 m and turned 0.0000 rad, over 0.0010 m or 0.0100 rad (min_motion, '
        'min_rotation or 4x its jitter) since the motion began')
    assert not f.moving and f.scene is None and len(f.samples) == 1
    assert f.left(scene_of(pose(0.2, 0.6)), now, SETTINGS) is None  # not following: nothing to end
    # the gripper, still in the motion it left, starts none until it has rested for
    # observed_rest_time 0.3 s (from 0.35 s on), not at its next pose from phase 0
    assert feed(f, [(0.3, 0.1), (0.35, 0.15), (0.5, 0.151), (0.6, 0.152)]) == [] and not f.moving
    assert feed(f, [(0.65, 0.153), (0.7, 0.17)]) == [(1, 'started')]
    # the last pose received at 0.7 s; pose_timeout 1 s
    assert f.left(scene_of(pose(0.2, 0.502)), round(1.7 * S), SETTINGS) is None
    assert f.silent(round(1.7 * S), SETTINGS) is None and f.moving
    assert f.silent(round(1.71 * S), SETTINGS) == 'no gripper pose for 1.01 s (pose_timeout 1.0 s)'
    assert f.left(scene_of(pose(0.2, 0.502)), round(1.71 * S), SETTINGS) == (
        'no gripper pose for 1.01 s (pose_timeout 1.0 s)')
    assert not f.moving


def test_an_object_ends_the_followed_motion_only_beyond_four_times_its_jitter():
    f = Follower()
    feed(f, [(0.0, 0.0), (0.1, 0.05)])
    f.scene = {'a': pose(0.0, 0.5)}
    now = round(0.2 * S)
    # steps of 2 mm back and forth: jitter 2 mm, the threshold 8 mm (over min_motion's 1)
    jittery = [pose(0.01 * k, 0.5 + 0.002 * (k % 2)) for k in range(21)]
    assert scene_of(*jittery).jitter() == {'a': (pytest.approx(0.002), 0.0)}
    assert f.left(scene_of(*jittery, pose(0.3, 0.5079)), now, SETTINGS) is None
    assert f.moving
    # one step of 1 cm is one of 20: the jitter stays 2 mm, and the object moved
    assert f.left(scene_of(*jittery, pose(0.3, 0.51)), now, SETTINGS) == (
        'a moved 0.0100 m and turned 0.0000 rad, over 0.0080 m or 0.0100 rad (min_motion, '
        'min_rotation or 4x its jitter) since the motion began')
    # poses republished unchanged add no step: no jitter (min_motion alone), nor a median of
    # zero where most are repeats
    assert scene_of(*[pose(0.01 * k, 0.5) for k in range(5)]).jitter() == {}
    repeated = [p for p in jittery for _ in range(3)]
    assert scene_of(*repeated).jitter() == {'a': (pytest.approx(0.002), 0.0)}


@pytest.fixture(scope='module')
def recorded():
    """Return a pick-and-place model of 6 realistic recordings, calibrated, and a held-out one."""
    split = realistic_split('pick_place', seed=4, n_test=1)
    demos = [r.demo() for r in split.train]
    return calibrate_observation(TPProMP.fit(demos), demos), split.test[0]


def test_the_remaining_path_is_the_cores_observation_from_now_via_points_on_top(recorded):
    model, test = recorded
    truth = test.truth
    f = Follower()
    n = int(0.4 * len(truth.times))  # 40 % observed
    for t, state in zip(truth.times[:n], test.states[:n]):  # received as stamped
        f.add(ObjectPose.of(RigidTransform.from_pose(state[:3], Q), Q, round(t * S),
                            round(t * S)), SETTINGS)
    assert f.moving and f.samples[0].stamp_ns == round(truth.times[1] * S)
    now = round(truth.times[n - 1] * S)  # an update as the last sample comes
    scene = {o: ObjectPose.of(p, p.quaternion, 0, 0) for o, p in test.frames.items()}
    seen = f.observe(model, scene, now)
    assert f.transforms() == test.frames  # the motion's scene, for every later update too
    jittered = {o: ObjectPose.of(RigidTransform.from_pose(p.b + 0.002, p.quaternion),
                                 p.quaternion, 0, 0) for o, p in test.frames.items()}
    again, mean = f.observe(model, jittered, now), seen.model.components[0].mean
    assert f.transforms() == test.frames and np.array_equal(again.model.components[0].mean, mean)
    elsewhere = model.observe({o: p.transform for o, p in jittered.items()}, *f.times_states())
    assert seen.trust is not None
    assert np.abs(elsewhere.model.components[0].mean - mean).max() > 1e-4
    out, avoided, infeasible = observed_step(seen, test.frames, now, [], [], SETTINGS, 'world')
    assert avoided is None and infeasible is None
    stamps, positions, _ = path_to_arrays(deserialize_message(out.path, Path))
    # pose k at now + (phase_k - phase) x duration: from now to the estimated end
    assert stamps[0] == now and len(stamps) == SETTINGS.n_points
    assert stamps[-1] - now == pytest.approx((1 - seen.phase) * seen.duration * S, abs=2)
    # the core's observation of the same samples, unchanged, timed from where the model's mean
    # path is half observed_motion_threshold from its start (the follower's first sample is
    # the last one within that of the rest): the model's time base
    start = truth.times[1]
    since = onset(model, test.frames, SETTINGS.observed_motion_threshold / 2)
    assert 0.02 < since < 0.2, since
    core = model.observe(test.frames, since + truth.times[1:n] - start, test.states[1:n])
    # (stamps rounded to ns)
    assert (core.phase, core.duration) == pytest.approx((seen.phase, seen.duration), abs=1e-8)
    expected = core.model.predict(test.frames, np.linspace(core.phase, 1, 100))[0][:, :3]
    assert np.abs(positions - expected).max() < 1e-6
    true_phase = (truth.times[n - 1] - start) / (truth.times[-1] - start)
    assert abs(seen.phase - true_phase) < 0.1, (seen.phase, true_phase)
    # an update 40 ms after the last sample came (an object pose set it off): the phase then,
    # at the estimated duration, where the Path stamped from then starts
    later = f.observe(model, scene, now + S // 25)
    assert later.phase == pytest.approx(seen.phase + 0.04 / seen.duration, abs=1e-12)
    assert np.array_equal(later.model.components[0].mean, mean)
    # a via-point 0.3 s from now, 5 cm off the path, pulls it to 2.1 cm (std 1 cm, against the
    # tight observed model)
    z = seen.phase + 0.3 / seen.duration
    k = int(np.argmin(np.abs(np.linspace(seen.phase, 1, 100) - z)))
    goal = positions[k] + [0.0, 0.0, 0.05]
    via = [TimedPoint((truth.times[n - 1] - start) + 0.3, goal)]
    pulled = path_to_arrays(deserialize_message(observed_step(
        seen, test.frames, now, via, [], SETTINGS, 'world')[0].path, Path))[1]
    assert np.linalg.norm(pulled[k] - goal) < 0.025 < 0.049 < np.linalg.norm(positions[k] - goal)


def test_the_onset_is_where_the_models_mean_path_leaves_its_start(recorded):
    model, test = recorded
    for distance in (0.005, 0.02):
        since = onset(model, test.frames, distance)
        z = np.linspace(0.0, since / model.duration + 0.02, 50)
        gone = np.linalg.norm(model.predict(test.frames, z)[0][:, :3] - model.predict(
            test.frames, [0.0])[0][0, :3], axis=1)
        # first that far at the onset's phase, to the grid's resolution (101 phases)
        assert np.interp(since / model.duration, z, gone) == pytest.approx(distance, rel=0.05)
        assert gone[z < since / model.duration].max() <= distance * 1.05
    assert onset(model, test.frames, 10.0) == 0.0  # never that far


def test_a_noisy_tracker_at_rest_starts_no_motion_and_a_real_one_starts_at_once():
    f = Follower()
    rng = np.random.default_rng(0)
    # 60 s at 30 Hz of a rest tracked with 2 mm of noise per axis (threshold 10 mm): told from
    # the oldest pose of the window alone, 3 false starts
    noise = rng.normal(0.0, 0.002, (1800, 3))
    rest = [(k / 30, *(np.array([0.5, 0.2, 0.1]) + e)) for k, e in enumerate(noise)]
    # then away along x at 0.15 m/s
    away = [(60 + k / 30, 0.5 + 0.005 * k, 0.2, 0.1) for k in range(1, 6)]
    events = [(i, e) for i, (t, *p) in enumerate(rest + away)
              if (e := f.add(ObjectPose.of(RigidTransform.from_pose(p, Q), Q, round(t * S),
                                           round(t * S)), SETTINGS)) is not None]
    assert events == [(1802, 'started')], events  # 15 mm off; the one before 10 mm
    # timed from the last pose within 5 mm of the rest (its oldest pose, noisy): the last one at
    # rest or the first away (5 mm out)
    assert round((60 - 1 / 30) * S) <= f.samples[0].stamp_ns <= round((60 + 1 / 30) * S)


@pytest.mark.parametrize('dim', [3, 7])
def test_the_other_modes_are_fused_at_their_ellipsoid_phases_alone(dim):
    """What a prediction publishes of the modes after the first: their ellipsoids, the same."""
    split = realistic_split('pouring', seed=0, n_test=1)
    demos = [Demo(d.times, d.states[:, :dim], d.frames, d.name)
             for d in (r.demo() for r in split.train)]
    plan = TPProMP.fit(demos, n_components=2).at_phases(SETTINGS.phases)
    poses = split.test[0].frames
    full, picked = plan.predict_modes(poses), predicted_modes(plan, poses, SETTINGS)
    picks = ellipsoid_phases(len(plan.phases), SETTINGS.n_ellipsoids)
    assert np.array_equal(picked[0].mean, full[0].mean)
    assert np.array_equal(picked[0].cov, full[0].cov)
    for mode, at_picks in zip(full[1:], picked[1:]):  # positions: a quaternion's sign may differ
        assert len(at_picks.mean) == len(picks) < len(mode.mean)
        np.testing.assert_allclose(at_picks.mean[:, :3], mode.mean[picks, :3], rtol=1e-12)
        np.testing.assert_allclose(at_picks.cov[:, :3, :3], mode.cov[picks, :3, :3], rtol=1e-10,
                                   atol=1e-14)
    published = [outputs(modes, plan, 0, [], SETTINGS, 'world') for modes in (full, picked)]
    assert published[0].path == published[1].path and published[0].poses == published[1].poses
    for mode, at_picks in zip(*(p.ellipsoids for p in published)):
        for a, b in zip(mode, at_picks):  # centres, diameters, axes
            np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-12)
    # no ellipsoids (the other modes at no phases), and more than the phases: as in full
    for n in (0, 1, 1000):
        settings = SETTINGS.changed({'n_ellipsoids': n})
        out = outputs(predicted_modes(plan, poses, settings), plan, 0, [], settings, 'world')
        assert [len(centres) for centres, *_ in out.ellipsoids] == [min(n, 100)] * 2
        assert out.path == published[0].path
