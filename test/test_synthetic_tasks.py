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
Synthetic pouring, shooting and sweeping tasks.

Reproducibility, the geometry of each task, noise, augmentation, splits.
"""

import numpy as np
import pytest
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.frames import quat_multiply
from tp_promp_ros.core.frames import quat_to_matrix
from tp_promp_ros.core.metrics import rotation_angle
from tp_promp_ros.datasets.synthetic import frame_yaw
from tp_promp_ros.datasets.synthetic_tasks import axis_quat
from tp_promp_ros.datasets.synthetic_tasks import jitter_knots
from tp_promp_ros.datasets.synthetic_tasks import keyframe_path
from tp_promp_ros.datasets.synthetic_tasks import POUR_LEFT
from tp_promp_ros.datasets.synthetic_tasks import POUR_RIGHT
from tp_promp_ros.datasets.synthetic_tasks import POURING
from tp_promp_ros.datasets.synthetic_tasks import pouring_demo
from tp_promp_ros.datasets.synthetic_tasks import pouring_scene
from tp_promp_ros.datasets.synthetic_tasks import pouring_with_truth
from tp_promp_ros.datasets.synthetic_tasks import rotate_scene
from tp_promp_ros.datasets.synthetic_tasks import SHOOTING
from tp_promp_ros.datasets.synthetic_tasks import shooting_with_truth
from tp_promp_ros.datasets.synthetic_tasks import SWEEPING
from tp_promp_ros.datasets.synthetic_tasks import sweeping_scene
from tp_promp_ros.datasets.synthetic_tasks import sweeping_with_truth
from tp_promp_ros.datasets.synthetic_tasks import task_config
from tp_promp_ros.datasets.synthetic_tasks import task_split
from tp_promp_ros.datasets.synthetic_tasks import task_with_truth
from tp_promp_ros.datasets.synthetic_tasks import TASKS
from tp_promp_ros.datasets.synthetic_tasks import wrap_angle

UP = np.array([0.0, 0.0, 1.0])


def _at_phase(demo, z):
    """State of a demo at phase z (nearest sample)."""
    return demo.states[int(np.argmin(np.abs(demo.phase - z)))]


def _conj(q):
    return np.asarray(q) * [-1, -1, -1, 1]


def _unit_xy(v):
    v = np.array([v[0], v[1], 0.0])
    return v / np.linalg.norm(v)


def _stroke(truth, height):
    """
    Noise-free samples on the stroke (sweep) line.

    Every sample at the stroke height, in time order.
    """
    return truth.states[truth.states[:, 2] < height + 1e-4, :3]


# -- reproducibility and splits ----------------------------------------------------------------

@pytest.mark.parametrize('task', TASKS)
def test_same_seed_same_split_other_seed_other_split(task):
    a, b, c = task_split(task, seed=5), task_split(task, seed=5), task_split(task, seed=6)
    for da, db in zip(a.train + [a.test, a.truth], b.train + [b.test, b.truth]):
        assert np.array_equal(da.times, db.times) and np.array_equal(da.states, db.states)
        assert da.frames == db.frames
    assert a.train_modes == b.train_modes and a.test_mode == b.test_mode
    assert not np.array_equal(a.train[0].states[0], c.train[0].states[0])
    # a Generator works as the seed and advances
    rng = np.random.default_rng(5)
    first = task_with_truth(task, 3, rng)
    assert np.array_equal(first[0].demo.states, task_with_truth(task, 3, 5)[0].demo.states)
    assert not np.array_equal(
        task_with_truth(task, 1, rng)[0].demo.states[0], first[0].demo.states[0])


@pytest.mark.parametrize('task, dim, frames, n_default', [
    ('pouring', 7, ['pitcher', 'cup'], 10), ('shooting', 3, ['puck', 'net'], 8),
    ('sweeping', 3, ['item', 'dustpan'], 8)])
def test_split_shapes_names_frames_and_modes(task, dim, frames, n_default):
    sp = task_split(task, seed=1)
    assert len(sp.train) == n_default and [d.name for d in sp.train
                                           ] == [f'demo_{i}' for i in range(n_default)]
    assert sp.test.name == 'test' and sp.truth.name == 'test_truth'
    for d in sp.train + [sp.test, sp.truth]:
        assert isinstance(d, Demo) and d.dim == dim and list(d.frames) == frames
    assert np.array_equal(sp.test.times, sp.truth.times) and sp.test.frames == sp.truth.frames
    if task == 'pouring':
        assert sorted(sp.train_modes) == [0] * 5 + [1] * 5 and sp.test_mode in (0, 1)
    else:
        assert sp.train_modes is None and sp.test_mode is None
    assert len(task_split(task, seed=1, n_train=3).train) == 3


@pytest.mark.parametrize('task', TASKS)
def test_split_regions(task):
    movable = {
        'pouring': ['pitcher', 'cup'],
        'shooting': ['puck'],
        'sweeping': ['item', 'dustpan']
    }[task]
    cfg = task_config(task)
    for seed in range(15):
        sp = task_split(task, seed, n_train=4, train_region='train', test_region='test')
        for d in sp.train:
            assert all(d.frames[n].b[1] < cfg.split_y for n in movable)
        assert max(sp.test.frames[n].b[1] for n in movable) > cfg.split_y + cfg.test_margin
    with pytest.raises(ValueError, match='task'):
        task_split('juggling')
    with pytest.raises(ValueError, match='region'):
        task_split(task, train_region='left')


@pytest.mark.parametrize('task', TASKS)
def test_sensor_noise_and_timing(task):
    sds = task_with_truth(task, 8, seed=3)
    cfg = task_config(task)
    resid = np.concatenate([sd.demo.states[:, :3] - sd.truth.states[:, :3] for sd in sds])
    assert abs(resid.mean()) < 2e-4 and 0.9e-3 < resid.std() < 1.1e-3
    lengths = []
    for sd in sds:
        assert np.allclose(np.diff(sd.demo.times), 1 / cfg.rate_hz)
        assert cfg.duration[0] - 0.02 <= sd.demo.duration <= cfg.duration[1] + 0.02
        lengths.append(len(sd.demo.times))
        # noise-free motion is smooth and starts and ends at rest
        steps = np.linalg.norm(np.diff(sd.truth.states[:, :3], axis=0), axis=1)
        assert steps.max() < 0.06 and steps[0] < 0.003 and steps[-1] < 0.003
    assert len(set(lengths)) > 4


# -- pouring -----------------------------------------------------------------------------------

def test_pouring_modes_balanced_and_test_mode_fair():
    sds = pouring_with_truth(12, seed=2)
    assert sorted(sd.mode for sd in sds) == [0] * 6 + [1] * 6
    assert len({tuple(sd.mode for sd in pouring_with_truth(8, s))
                for s in range(6)}) > 1  # order is shuffled
    modes = [task_split('pouring', s, n_train=2).test_mode for s in range(60)]
    assert 18 <= sum(modes) <= 42
    assert [sd.mode for sd in pouring_with_truth(3, 0, modes=[1, 1, 0])] == [1, 1, 0]
    with pytest.raises(ValueError, match='mode'):
        pouring_demo(0, pouring_scene(0), mode=2)
    with pytest.raises(ValueError, match='modes'):
        pouring_with_truth(3, 0, modes=[1])


def test_pouring_quaternions_unit_and_sign_continuous():
    for sd in pouring_with_truth(10, seed=4):
        for d in (sd.demo, sd.truth):
            assert np.allclose(np.linalg.norm(d.states[:, 3:], axis=1), 1.0, atol=1e-9)
        assert np.sum(sd.truth.states[1:, 3:] * sd.truth.states[:-1, 3:], axis=1).min() > 0.99
        assert np.sum(sd.demo.states[1:, 3:] * sd.demo.states[:-1, 3:], axis=1).min() > 0.98


def test_pouring_orientation_noise_level():
    sds = pouring_with_truth(6, seed=8)
    ang = np.degrees(
        np.concatenate(
            [rotation_angle(sd.demo.states[:, 3:], sd.truth.states[:, 3:]) for sd in sds]))
    # rotation vector N(0, 0.5 deg^2) per axis: RMS angle 0.5 * sqrt(3) = 0.87 deg
    assert 0.8 < np.sqrt(np.mean(ang ** 2)) < 0.95 and ang.max() < 3.0


def pitcher_axes(quaternions, config=POURING):
    """Pitcher rotation matrices (..., 3, 3) held by a gripper at ``quaternions`` (..., 4)."""
    q = np.asarray(quaternions, dtype=float)
    G = quat_to_matrix(config.grasp_quaternion)
    R = np.array([quat_to_matrix(qi / np.linalg.norm(qi)) for qi in q.reshape(-1, 4)])
    return (R @ G.T).reshape(q.shape[:-1] + (3, 3))


def test_pouring_tilt_at_mid_trajectory_tips_the_spout_towards_the_cup():
    for sd in pouring_with_truth(30, seed=6):
        t = sd.truth
        mid = _at_phase(t, 0.5)
        R = pitcher_axes(mid[3:])
        tilt = np.degrees(np.arccos(np.clip(R[:, 2] @ UP, -1, 1)))
        assert 89.9 < tilt < 110.1
        # the spout (+x) points down and the pitcher's top leans over the cup
        assert R[2, 0] < -0.9
        to_cup = _unit_xy(t.frames['cup'].b - mid[:3])
        assert _unit_xy(R[:, 2]) @ to_cup > 0.95
        # upright at the start and the end
        for state in (t.states[0], t.states[-1]):
            assert pitcher_axes(state[3:])[2, 2] > 1 - 1e-12


def test_pouring_position_side_in_the_cup_frame_follows_the_mode():
    sds = pouring_with_truth(30, seed=7)
    assert {sd.mode for sd in sds} == {POUR_LEFT, POUR_RIGHT}
    for sd in sds:
        local = sd.truth.frames['cup'].to_local(_at_phase(sd.truth, 0.5)[:3])
        sign = 1.0 if sd.mode == POUR_LEFT else -1.0
        assert sign * local[1] > 0.10 and abs(local[0]) < 0.05 and 0.18 < local[2] < 0.25


def test_pouring_grasp_fixed_in_pitcher_frame_large_turn_and_put_back():
    sds = pouring_with_truth(20, seed=9)
    grasp = np.array(POURING.grasp_position)
    put_back = []
    for sd in sds:
        t, pitcher = sd.truth, sd.truth.frames['pitcher']
        # the orientation in the pitcher frame at the start is exactly the grasp orientation
        local_q = quat_multiply(_conj(pitcher.quaternion), t.states[0, 3:])
        assert abs(local_q @ POURING.grasp_quaternion) > 1 - 1e-12
        # the grasp (closest approach to the handle before the carry) is within ~1.5 cm of the
        # handle
        early = t.phase < 0.2
        d_handle = np.linalg.norm(pitcher.to_local(t.states[early, :3]) - grasp, axis=1)
        assert d_handle.min() < 0.015
        # orientation turns by more than 90 degrees away from the start
        assert np.degrees(rotation_angle(t.states[0, 3:], t.states[:, 3:])).max() > 90
        # the pitcher is put back near its start: late in the demo the gripper is back at the
        # handle's old place
        put_back.append(
            np.linalg.norm(pitcher.to_local(t.states[t.phase > 0.75, :3]) - grasp, axis=1).min())
        assert np.linalg.norm(
            pitcher.to_local(t.states[-1, :3]) - pitcher.to_local(t.states[0, :3])) < 0.12
    assert max(put_back) < 0.05 and np.median(put_back) < 0.02


def test_pouring_yaws_and_separation():
    rng = np.random.default_rng(0)
    scenes = [pouring_scene(rng) for _ in range(200)]
    py = np.array([frame_yaw(s['pitcher']) for s in scenes])
    cy = np.array([frame_yaw(s['cup']) for s in scenes])
    assert py.min() < -0.9 and py.max() > 0.9 and np.all(np.abs(py) <= np.pi / 3)
    assert np.all(np.abs(cy) <= np.pi / 6)
    assert min(np.linalg.norm(s['pitcher'].b - s['cup'].b)
               for s in scenes) >= POURING.min_separation


# -- shooting ----------------------------------------------------------------------------------

def test_shooting_stroke_is_straight_along_puck_to_net_through_the_puck():
    for sd in shooting_with_truth(30, seed=11):
        t = sd.truth
        puck, net = t.frames['puck'].b, t.frames['net'].b
        pts = _stroke(t, SHOOTING.stroke_height)
        centre = pts.mean(axis=0)
        direction = np.linalg.svd(pts - centre)[2][0]
        direction *= np.sign(direction @ (net - puck))
        u = _unit_xy(net - puck)
        assert np.degrees(np.arccos(np.clip(direction @ u, -1, 1))) < 3.0
        # straight: every stroke sample within 1 mm of the fitted line
        off = (pts - centre) - np.outer((pts - centre) @ direction, direction)
        assert np.linalg.norm(off, axis=1).max() < 1e-3
        # passes within 1 cm of the puck (in the table plane), from behind it to beyond it
        rel = puck - centre
        miss = rel - (rel @ direction) * direction
        assert np.linalg.norm(miss[:2]) < 0.01
        along = (pts - puck) @ u
        assert along[0] < -0.12 and along[-1] > 0.11


def test_shooting_aim_point_is_tight_only_in_the_pair_frame():
    sds = shooting_with_truth(40, seed=12)
    pair, own = [], []
    for sd in sds:
        t = sd.truth
        aim = _stroke(t, SHOOTING.stroke_height)[0]
        puck = t.frames['puck']
        u = _unit_xy(t.frames['net'].b - puck.b)
        pair.append([(aim - puck.b) @ u, (aim - puck.b) @ np.cross(UP, u), aim[2]])
        own.append(puck.to_local(aim))
    pair, own = np.array(pair), np.array(own)
    assert np.all(np.std(pair, axis=0) < 0.015) and -0.17 < pair[:, 0].mean() < -0.13
    assert np.std(own[:, :2],
                  axis=0).min() > 0.08  # puck yaw is random: its own frame spreads the aim point
    assert len({tuple(sd.truth.frames['net'].b) for sd in sds}) == 1
    yaws = [frame_yaw(sd.truth.frames['puck']) for sd in sds]
    assert min(yaws) < -2.5 and max(yaws) > 2.5


# -- sweeping ----------------------------------------------------------------------------------

def test_sweeping_scene_item_in_front_of_the_opening():
    rng = np.random.default_rng(1)
    for _ in range(200):
        s = sweeping_scene(rng)
        rel = s['item'].b - s['dustpan'].b
        assert SWEEPING.item_distance[0] <= np.linalg.norm(rel) <= SWEEPING.item_distance[1]
        assert np.degrees(np.arccos(
            _unit_xy(rel) @ s['dustpan'].A[:, 0])) <= SWEEPING.item_cone_deg + 1e-9


def test_sweeping_sweeps_the_item_in_a_straight_line_into_the_dustpan():
    for sd in sweeping_with_truth(30, seed=13):
        t = sd.truth
        item, pan = t.frames['item'].b, t.frames['dustpan']
        pts = _stroke(t, SWEEPING.sweep_height)
        u = _unit_xy(pan.b - item)
        # the sweep ends inside the dustpan's footprint
        end = pan.to_local(pts[-1])
        assert -SWEEPING.pan_depth <= end[0] < 0.0 and abs(end[1]) <= SWEEPING.pan_width / 2
        # it starts behind the item, on the item->dustpan line, and runs straight through the item
        along = (pts - item) @ u
        assert -0.085 < along[0] < -0.055 and np.all(np.diff(along) > -1e-9)
        d = (pts[-1] - pts[0]) / np.linalg.norm(pts[-1] - pts[0])
        assert np.degrees(np.arccos(d @ u)) < 3.0
        rel = item - pts[0]
        assert np.linalg.norm((rel - (rel @ d) * d)[:2]) < 0.01


def test_augmentation_rotates_about_the_dustpan_vertical_axis():
    sds = sweeping_with_truth(4, seed=14, n_augment=2)
    assert [sd.demo.name for sd in sds[:3]] == ['demo_0', 'demo_0_rot_0', 'demo_0_rot_1']
    assert len(sds) == 12
    angles = []
    for k in range(4):
        base = sds[3 * k]
        for rot in sds[3 * k + 1:3 * k + 3]:
            for a, b in ((base.demo, rot.demo), (base.truth, rot.truth)):
                assert np.allclose(b.frames['dustpan'].b, a.frames['dustpan'].b)
                assert np.isclose(np.linalg.norm(b.frames['item'].b - b.frames['dustpan'].b),
                                  np.linalg.norm(a.frames['item'].b - a.frames['dustpan'].b))
                assert np.allclose(b.states[:, 2], a.states[:, 2])
                assert np.allclose(
                    np.linalg.norm(b.states[:, :2] - b.frames['dustpan'].b[:2], axis=1),
                    np.linalg.norm(a.states[:, :2] - a.frames['dustpan'].b[:2], axis=1))
                # one rigid rotation: every frame's local trajectory is unchanged
                for name in ('item', 'dustpan'):
                    assert np.allclose(b.frames[name].to_local(b.states),
                                       a.frames[name].to_local(a.states))
            turn = wrap_angle(
                frame_yaw(rot.demo.frames['dustpan']) - frame_yaw(base.demo.frames['dustpan']))
            a0 = base.demo.frames['item'].b - base.demo.frames['dustpan'].b
            a1 = rot.demo.frames['item'].b - rot.demo.frames['dustpan'].b
            item_turn = np.arctan2(a0[0] * a1[1] - a0[1] * a1[0], a0[:2] @ a1[:2])
            assert abs(wrap_angle(turn - item_turn)) < 1e-9
            angles.append(turn)
    assert np.ptp(angles) > 2.0


def test_rotate_scene_rotates_orientations_too():
    sd = pouring_with_truth(1, seed=15)[0]
    rot = rotate_scene(sd, 0.7, pivot='cup')
    assert rot.mode == sd.mode and np.allclose(rot.demo.frames['cup'].b, sd.demo.frames['cup'].b)
    for a, b in ((sd.demo, rot.demo), (sd.truth, rot.truth)):
        assert np.allclose(rotation_angle(a.states[:, 3:], b.states[:, 3:]), 0.7)
        for name in ('pitcher', 'cup'):
            qa = quat_multiply(_conj(a.frames[name].quaternion), a.states[:, 3:])
            qb = quat_multiply(_conj(b.frames[name].quaternion), b.states[:, 3:])
            assert np.abs(np.sum(qa * qb, axis=1)).min() > 1 - 1e-12


# -- shared helpers ----------------------------------------------------------------------------

def test_keyframe_path_holds_keyframes_and_rests_there():
    knots = np.array([0.0, 0.3, 0.5, 1.0])
    values = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 2.0, 0.5]])
    s = np.linspace(0, 1, 10001)
    path = keyframe_path(s, knots, values, lift=[0.2, 0.0, 0.0])
    for k, v in zip(knots, values):
        assert np.allclose(path[np.argmin(np.abs(s - k))], v, atol=1e-12)
    vel = np.linalg.norm(np.diff(path, axis=0), axis=1) / (s[1] - s[0])
    for k in knots[1:-1]:
        assert vel[int(k * 10000) - 1] < 1e-2
    assert np.allclose(path[(s > 0.3) & (s < 0.5)], values[1])      # a hold
    assert abs(path[1500, 2] - 0.2) < 1e-9  # lift: height bump peak mid-segment
    assert np.allclose(keyframe_path([0.0, 0.5, 1.0], [0.0, 1.0], [0.0, 2.0]), [0.0, 1.0, 2.0])


def test_jitter_knots_and_axis_quat():
    rng = np.random.default_rng(0)
    base = np.array(POURING.knots)
    for _ in range(200):
        k = jitter_knots(rng, base, 0.015)
        assert k[0] == 0 and k[-1] == 1 and np.all(np.abs(k - base) <= 0.015) and np.all(
            np.diff(k) > 0)
    with pytest.raises(ValueError, match='knots'):
        jitter_knots(rng, [0.0, 0.5, 0.51, 1.0], 0.02)
    q = axis_quat([0.0, 1.0, 0.0], np.radians([0.0, 90.0]))
    assert np.allclose(quat_to_matrix(q[1]) @ [1, 0, 0], [0, 0, -1])      # +y turns +x down
    assert np.allclose(q[0], [0, 0, 0, 1])
    assert np.allclose(wrap_angle([np.pi, -np.pi, 3 * np.pi / 2]), [-np.pi, -np.pi, -np.pi / 2])
