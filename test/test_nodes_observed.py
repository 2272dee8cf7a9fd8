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
predictor_node with observed_topic, a real process: a held-out recording replayed in real time.

The gripper and object topics of a held-out realistic recording are written to a bag and
replayed (``bag_replay``) into the predictor; the remaining paths it publishes while the motion
unfolds are scored against the recording's rest of motion, as the core's evaluation scores them
(:func:`tp_promp_ros.core.observe.errors_after`: at the true phases after the observed part),
against the scene-only path published before the motion.  Bad gripper poses are refused with
their reason.
"""

from dataclasses import replace

from geometry_msgs.msg import PoseStamped, TransformStamped
from msg_adapters.arrays import path_to_arrays, stamp_to_ns
from msg_adapters.ros import pose_stamped_msg, time_msg
from nav_msgs.msg import Path
import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from test_nodes_replay import predictor_command, replay_until_done
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.core.observe import calibrate_observation
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.realistic import realistic_split, write_recording_bags
from tp_promp_ros.evaluation.following import scored_updates
from tp_promp_ros.testing.client import (call, Collector, latched_reader, set_parameters,
                                         spin_for, spin_until, wait_matched)

#: The split replayed: shooting (3-D, objects puck and net), 6 training recordings; its test
#: recording has 27 samples over 2.07 s at 12.6 Hz.
TASK, SEED = 'shooting', 1
#: Samples the gripper is held still after the recording: 1.27 s, over observed_rest_time (1 s).
REST_SAMPLES = 16


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Return the model file (calibrated), the held-out recording and its bag."""
    folder = tmp_path_factory.mktemp('observed')
    split = realistic_split(TASK, seed=SEED, n_test=1)
    demos = [r.demo() for r in split.train]
    save_model(calibrate_observation(TPProMP.fit(demos), demos), folder / 'model.npz')
    # the gripper at its true sample times, as a live tracker streams it, then held still for
    # REST_SAMPLES more (the recording's own rests are at most 0.1 s, under observed_rest_time)
    test = split.test[0]
    dt = np.diff(test.truth.times).mean()
    live = replace(test, times=np.r_[test.truth.times,
                                     test.truth.times[-1] + dt * np.arange(1, REST_SAMPLES + 1)],
                   states=np.vstack([test.states, np.repeat(test.states[-1:], REST_SAMPLES, 0)]))
    (bag,) = write_recording_bags([live], folder / 'bags')
    return folder / 'model.npz', test, bag


def test_replayed_motion_is_followed_closer_than_the_scene_alone(recorded, launch, node):
    model, test, bag = recorded
    truth = test.truth
    sent = []  # (when it was published, its stamp) ns of each gripper pose
    node.create_subscription(PoseStamped, '/gripper/pose', lambda m, info: sent.append(
        (info['source_timestamp'], stamp_to_ns(m.header.stamp))), 100)
    # the default min_motion and min_rotation under the bag's object jitter (1 mm, 0.5 deg per
    # message): 4x each object's own jitter keeps the motion followed
    with launch(predictor_command(model, '/observed_test/model', '-p', 'pose_qos_depth:=200',
                                  '-p', 'observed_topic:=/gripper/pose')) as predictor:
        paths = Collector(node, Path, '/predictor_node/path', latched_reader(100))
        progress = Collector(node, Float64MultiArray, '/predictor_node/progress',
                             latched_reader(100))
        paths.wait_publisher()
        begun = node.get_clock().now().nanoseconds
        replay_until_done(node, [str(bag), '--wait-for', '/gripper/pose:2,/puck/pose,/net/pose',
                                 '--wait-subscribers', '20'])
        spin_for(node, 1.0)
        predictor.wait_for(r'/gripper/pose: gripper motion started')
        predictor.wait_for(r'/gripper/pose: gripper motion rested')
        assert len(predictor.lines_matching('gripper motion started')) == 1, predictor.output
        assert not predictor.lines_matching('followed no more'), predictor.output
        # a WARN line only for a re-estimation over the budget (under load: it is then spaced)
        assert predictor.alive() and not predictor.lines_matching(
            r'Traceback|^(?!.*ms budget: the next waits).*WARN'), predictor.output
    # the followed paths are stamped with the node clock, the scene-only ones at the newest
    # object stamp (bag time, 2023)
    followed = [p for p in paths.messages if stamp_to_ns(p.header.stamp) >= begun]
    scene_only = [i for i, p in enumerate(paths.messages) if stamp_to_ns(p.header.stamp) < begun]
    seen = [m.data for m in progress.messages if len(m.data)]
    assert len(sent) == len(truth.times) + REST_SAMPLES and len(followed) == len(seen) >= 8
    assert [len(m.data) for m in progress.messages][-1] == 0  # at rest: the scene alone again
    assert scene_only[-1] == len(paths.messages) - 1 and scene_only[0] == 0
    _, static, _ = path_to_arrays(paths.messages[scene_only[0]])
    for path, (phase, duration, *weights) in zip(followed, seen):
        assert weights == [1.0]
        stamps, _, _ = path_to_arrays(path)
        assert stamps[0] == stamp_to_ns(path.header.stamp) and len(stamps) == 100
        assert phase + (stamps[-1] - stamps[0]) / 1e9 / duration == pytest.approx(1.0, abs=1e-6)
    updates = scored_updates(sent, [path_to_arrays(p)[:2] for p in followed],
                             [m[:2] for m in seen], truth.states[:, :3], static)
    # (true phase, rest ratio, end observed, end static, phase error)
    rows = [(u.true_phase, u.rest / u.rest_static, u.end, u.end_static, u.phase_error)
            for u in updates]
    rows = np.array(rows)
    text = '\n'.join(' '.join(f'{v:.3f}' for v in r) for r in rows)
    late = rows[:, 0] >= 0.3
    assert late.sum() >= 5, text
    # measured: the rest 0.57 - 0.71x the scene-only path's error in the first 12 % of the
    # motion; past 30 %, over 10 runs of earlier trees and 2 of this one, median 0.21 - 0.24x
    # and at most 0.31 - 0.61x: the most from one sample near 65 - 77 % that an update reaches
    # in some runs only (when, the replay's timing decides, under load too); the end 5 - 84 mm
    # off against the scene-only 157 mm; the phase past 30 % 0.002 - 0.027 off, median 0.011
    # (timed from the follower's start instead of the model's onset 0.011 - 0.043, median
    # 0.028)
    assert np.median(rows[late, 1]) < 0.45 and rows[late, 1].max() < 0.75, text
    assert np.median(rows[late, 1]) < rows[0, 1] < 1.0, text  # closer as the motion unfolds
    assert np.all(rows[:, 2] <= rows[:, 3] + 0.005), text
    assert np.median(rows[late, 4]) < 0.05, text


def publish_scene(node, test):
    """Publish the recording's object poses once, stamped now, once matched; now (ns)."""
    now = node.get_clock().now().nanoseconds
    for f, pose in test.frames.items():
        pub = node.create_publisher(PoseStamped, f'/{f}/pose', 10)
        wait_matched(node, pub)
        pub.publish(pose_stamped_msg(pose.b, pose.quaternion, 'world', now))
    return now


def test_bad_gripper_poses_are_refused_with_the_reason_and_the_node_serves_on(
        recorded, launch, node):
    model, test, _ = recorded
    pub = node.create_publisher(PoseStamped, '/bad_gripper/pose', 10)
    with launch(predictor_command(model, '/observed_bad/model', '-p',
                                  'observed_topic:=/bad_gripper/pose')) as predictor:
        paths = Collector(node, Path, '/predictor_node/path', latched_reader(100))
        paths.wait_publisher()
        wait_matched(node, pub)
        now = publish_scene(node, test)
        paths.wait(1)
        start = test.states[0, :3]
        for k, (frame, position) in enumerate([
                ('map', start), ('world', [np.nan, 0.0, 0.0]), ('world', start),
                ('world', start + [1.0, 0.0, 0.0]), ('world', start)]):
            pub.publish(pose_stamped_msg(position, [0.0, 0.0, 0.0, 1.0], frame,
                                         now + k * 100_000_000))
        predictor.wait_for(r"gripper: pose in frame 'map', expected fixed_frame 'world'; ignored")
        predictor.wait_for(r'gripper: pose is not finite')
        predictor.wait_for(r'gripper: moved at 10\.00 m/s since the previous pose, over '
                           r'observed_max_speed 5\.0 m/s; ignored')
        assert predictor.alive() and not predictor.lines_matching('gripper motion started')
        assert not predictor.lines_matching('Traceback')


def test_a_transform_stamped_gripper_is_followed_too(recorded, launch, node):
    model, test, _ = recorded
    pub = node.create_publisher(TransformStamped, '/tf_gripper', 10)
    with launch(predictor_command(model, '/observed_tf/model', '-p', 'observed_topic:=/tf_gripper',
                                  '-p', 'observed_type:=TransformStamped')) as predictor:
        progress = Collector(node, Float64MultiArray, '/predictor_node/progress',
                             latched_reader(100))
        progress.wait_publisher()
        wait_matched(node, pub)
        now = publish_scene(node, test)
        # the recording's samples 0.1 s apart in stamp and wall time (its own spacing is 0.08 s),
        # as a tracker streams them, until two re-estimations came (a loaded node's next update
        # waits for its last one's cost: samples sent faster could all fall in that wait)
        for k, state in enumerate(test.states):
            msg = TransformStamped(child_frame_id='gripper')
            msg.header.frame_id, msg.header.stamp = 'world', time_msg(now + k * 100_000_000)
            t = msg.transform.translation
            t.x, t.y, t.z = (float(v) for v in state[:3])
            msg.transform.rotation.w = 1.0
            pub.publish(msg)
            spin_for(node, 0.1)
            if len(progress.messages) >= 2:
                break
        predictor.wait_for(r'/tf_gripper: gripper motion started')
        spin_until(node, lambda: len(progress.messages) >= 2, 5.0, predictor.output)
        last = progress.messages[-1]
        assert 0.0 < last.data[0] < 1.0 and list(last.data[2:]) == [1.0], predictor.output
        # every stream silent now, the scene's poses too: the node's own timer ends the motion
        # pose_timeout (1 s) after the last gripper pose, and ~/progress says so
        predictor.wait_for(r'no gripper pose for 1\.\d\d s \(pose_timeout 1\.0 s\): the observed '
                           r'motion is followed no more', 5.0)
        spin_until(node, lambda: len(progress.messages[-1].data) == 0, 2.0, predictor.output)
        # the one WARN: no scene-only prediction either, its poses being as old
        assert not predictor.lines_matching(r'Traceback|WARN(?!.*not predicting: stale pose)'), (
            predictor.output)


def test_models_loaded_while_a_mixture_is_followed_leave_no_stale_mode_weights(
        tmp_path, launch, node):
    # pouring (7-D, pour from the left or the right): a 2-mode and a 1-mode model of its demos
    split = realistic_split('pouring', seed=1, n_test=1)
    demos, test = [r.demo() for r in split.train], split.test[0]
    save_model(TPProMP.fit(demos, n_components=2), tmp_path / 'two.npz')
    save_model(TPProMP.fit(demos), tmp_path / 'one.npz')
    topics = {f: f'/mix_test/{f}/pose' for f in test.frames}
    scene_pubs = {f: node.create_publisher(PoseStamped, t, 10) for f, t in topics.items()}
    gripper = node.create_publisher(PoseStamped, '/mix_test/gripper', 10)
    stamp = [node.get_clock().now().nanoseconds]

    def stream(states, scene=True, until=None):
        """Send gripper states 0.1 s apart (stamps and wall time), the scene with each."""
        for state in states:
            now = node.get_clock().now().nanoseconds
            for f, pose in (test.frames if scene else {}).items():
                scene_pubs[f].publish(pose_stamped_msg(pose.b, pose.quaternion, 'world', now))
            stamp[0] += 100_000_000
            gripper.publish(pose_stamped_msg(state[:3], state[3:], 'world', stamp[0]))
            spin_for(node, 0.1)
            if until and until():
                return

    def weights():
        """Return the number of mode weights ~/progress gives now (-1: empty, no motion)."""
        data = progress.messages[-1].data if progress.messages else None
        return None if data is None else len(data) - 2 if len(data) else -1

    def reload(path):
        assert set_parameters(node, '/mix_predictor', model_path=str(path))[0].successful
        assert call(node, Trigger, '/mix_predictor/reload', Trigger.Request()).success

    extra = ['-r', '__node:=mix_predictor', '-p', 'observed_topic:=/mix_test/gripper', '-p',
             'pose_timeout:=0.5', *(a for f, t in topics.items() for a in
                                    ('-p', f'pose_topics.{f}:={t}'))]
    rest = int(1.3 / 0.1)  # samples over observed_rest_time (1 s)
    with launch(predictor_command(tmp_path / 'two.npz', '/mix_test/model', *extra)) as predictor:
        progress = Collector(node, Float64MultiArray, '/mix_predictor/progress',
                             latched_reader(100))
        progress.wait_publisher()
        for pub in [*scene_pubs.values(), gripper]:
            wait_matched(node, pub)
        # followed by the 2-mode model, then the scene goes stale (pose_timeout 0.5 s) while
        # the gripper moves on: no prediction, the motion still followed
        stream(test.states, until=lambda: weights() == 2)
        assert weights() == 2, predictor.output
        mark = predictor.mark()
        stream(test.states[-10:], scene=False,
               until=lambda: predictor.lines_matching('not predicting: stale pose', mark))
        assert weights() == 2, predictor.output
        # a 1-mode model loaded meanwhile: the followed motion ends and ~/progress says so at
        # once, though no prediction can be published (the 2 weights of the old model before)
        reload(tmp_path / 'one.npz')
        spin_until(node, lambda: weights() == -1, 2.0, predictor.output)
        # the scene back, a rest, a motion: followed with one mode; the 2-mode model back while
        # it is: ~/progress empty, then the next motion with two weights
        stream(np.repeat(test.states[:1], rest, 0))
        stream(test.states, until=lambda: weights() == 1)
        assert progress.messages[-1].data[2:].tolist() == [1.0], predictor.output
        reload(tmp_path / 'two.npz')
        spin_until(node, lambda: weights() == -1, 2.0, predictor.output)
        stream(np.repeat(test.states[-1:], rest, 0))
        stream(test.states[::-1], until=lambda: weights() == 2)
        assert weights() == 2 and sum(progress.messages[-1].data[2:]) == pytest.approx(1.0)
        assert predictor.alive() and not predictor.lines_matching('Traceback'), predictor.output
