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
The synthetic pick-and-place generator.

Reproducibility, scene regions, frame structure, timing, noise.
"""

import numpy as np
import pytest
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.datasets.synthetic import DEFAULT_CONFIG
from tp_promp_ros.datasets.synthetic import extrapolation_split_with_truth
from tp_promp_ros.datasets.synthetic import frame_yaw
from tp_promp_ros.datasets.synthetic import height_bump
from tp_promp_ros.datasets.synthetic import keyframe_path
from tp_promp_ros.datasets.synthetic import minimum_jerk
from tp_promp_ros.datasets.synthetic import nominal_pick_place_motion
from tp_promp_ros.datasets.synthetic import pick_and_place
from tp_promp_ros.datasets.synthetic import pick_and_place_demo
from tp_promp_ros.datasets.synthetic import pick_and_place_path
from tp_promp_ros.datasets.synthetic import pick_and_place_scene
from tp_promp_ros.datasets.synthetic import pick_and_place_with_truth
from tp_promp_ros.datasets.synthetic import PickPlaceConfig
from tp_promp_ros.datasets.synthetic import sample_pick_place_motion
from tp_promp_ros.datasets.synthetic import time_warp

CFG = DEFAULT_CONFIG


def _on_table(pose):
    (x0, x1), (y0, y1) = CFG.table_x, CFG.table_y
    return x0 <= pose.b[0] <= x1 and y0 <= pose.b[1] <= y1 and pose.b[2] == 0.0


def test_same_seed_same_demos_other_seed_other_demos():
    a = pick_and_place(5, seed=7, n_distractors=2)
    b = pick_and_place(5, seed=7, n_distractors=2)
    c = pick_and_place(5, seed=8, n_distractors=2)
    for da, db in zip(a, b):
        assert np.array_equal(da.times, db.times)
        assert np.array_equal(da.states, db.states)
        assert da.frames == db.frames
    assert not np.array_equal(a[0].frames['object_a'].b, c[0].frames['object_a'].b)
    # A Generator works as the seed too, and advances: two calls give different demos.
    rng = np.random.default_rng(7)
    first = pick_and_place(5, seed=rng, n_distractors=2)
    assert np.array_equal(first[3].states, a[3].states)
    assert not np.array_equal(pick_and_place(1, seed=rng)[0].states[0], a[0].states[0])


def test_demo_names_types_and_frames():
    demos = pick_and_place(4, seed=1, n_distractors=3)
    assert [d.name for d in demos] == ['demo_0', 'demo_1', 'demo_2', 'demo_3']
    for d in demos:
        assert isinstance(d, Demo) and d.dim == 3
        assert list(
            d.frames) == ['object_a', 'object_b', 'distractor_1', 'distractor_2', 'distractor_3']
        for pose in d.frames.values():
            assert _on_table(pose)
            # yaw-only rotation: z axis stays vertical
            assert np.allclose(pose.A[:, 2], [0, 0, 1]) and np.allclose(pose.A[2], [0, 0, 1])


@pytest.mark.parametrize('region', ['train', 'test', 'any'])
def test_scene_regions_separation_and_yaw_range(region):
    rng = np.random.default_rng(3)
    scenes = [pick_and_place_scene(rng, region, n_distractors=2) for _ in range(200)]
    ys = np.array([[s['object_a'].b[1], s['object_b'].b[1]] for s in scenes])
    if region == 'train':
        assert np.all(ys < CFG.split_y)
    elif region == 'test':
        assert np.all(ys.max(axis=1) > CFG.split_y + CFG.test_margin)
    else:
        assert (ys < 0).any() and (ys > 0).any()
    for s in scenes:
        pts = [p.b for p in s.values()]
        assert all(_on_table(p) for p in s.values())
        assert np.linalg.norm(pts[0] - pts[1]) >= CFG.min_separation
        for i in range(len(pts)):
            for j in range(i):
                assert np.linalg.norm(pts[i] - pts[j]) >= CFG.min_separation / 2
    yaws = np.array([frame_yaw(s['object_a']) for s in scenes])
    assert yaws.min() < -2.5 and yaws.max() > 2.5   # the full circle of yaws is used


def test_bad_region_is_rejected():
    with pytest.raises(ValueError, match='region'):
        pick_and_place_scene(np.random.default_rng(0), 'left')


def test_start_is_tight_in_frame_a_end_tight_in_frame_b():
    sds = pick_and_place_with_truth(40, seed=11, region='any')
    start_a = np.array([sd.truth.frames['object_a'].to_local(sd.truth.states[0]) for sd in sds])
    end_b = np.array([sd.truth.frames['object_b'].to_local(sd.truth.states[-1]) for sd in sds])
    start_dev = np.linalg.norm(start_a - CFG.start_offset, axis=1)
    end_dev = np.linalg.norm(end_b - CFG.end_offset, axis=1)
    assert start_dev.max() < 0.05 and end_dev.max() < 0.05
    # jitter of 1 cm per axis: RMS distance sqrt(3) cm
    assert 0.012 < np.sqrt(np.mean(start_dev ** 2)) < 0.023
    assert 0.012 < np.sqrt(np.mean(end_dev ** 2)) < 0.023
    # ... while in the world (relative to the object position) the yaw spreads them out:
    start_world_rel = np.array([sd.truth.states[0] - sd.truth.frames['object_a'].b for sd in sds])
    assert np.std(start_world_rel[:, :2],
                  axis=0).min() > 1.5 * np.std(start_a[:, :2], axis=0).max()
    # The start is far from B's frame offset and the end far from A's: each end belongs to one
    # frame.
    end_a = np.array([sd.truth.frames['object_a'].to_local(sd.truth.states[-1]) for sd in sds])
    assert np.linalg.norm(end_a - CFG.end_offset, axis=1).mean() > 0.15


def _at_phase(demo, phase):
    return np.array([np.interp(phase, demo.phase, demo.states[:, j]) for j in range(3)])


def test_motion_leaves_along_a_and_arrives_along_b():
    """
    The first third is fixed in A's frame (out along A's -x and up).

    The last third in B's (in along B's -x, down); the keypoints of the path are passed near, in
    their own object's frame, whatever the yaws.
    """
    nominal = nominal_pick_place_motion()
    for sd in pick_and_place_with_truth(30, seed=5, region='any'):
        a, b = sd.truth.frames['object_a'], sd.truth.frames['object_b']
        start, end = sd.truth.states[0], sd.truth.states[-1]
        # lift-off: the displacement over the first 20 % of the motion, in A's frame, points along
        # -x and up
        out = a.to_local(_at_phase(sd.truth, 0.2)) - a.to_local(start)
        assert out[0] < -0.8 * np.linalg.norm(out[:2]) and out[2] > 0.015
        # placing: the displacement over the last 20 %, in B's frame, points along -x and down
        into = b.to_local(end) - b.to_local(_at_phase(sd.truth, 0.8))
        assert into[0] < -0.8 * np.linalg.norm(into[:2]) and into[2] < -0.015
        # the path passes within a few cm of the retreat point (A's frame) and the approach point
        # (B's frame)
        retreat = np.linalg.norm(a.to_local(sd.truth.states) - nominal.retreat, axis=1).min()
        approach = np.linalg.norm(b.to_local(sd.truth.states) - nominal.approach, axis=1).min()
        assert retreat < 0.05 and approach < 0.05
        # the transport is lifted above both end points, peaking mid-motion
        z = sd.truth.states[:, 2]
        assert z.max() > max(start[2], end[2]) + 0.08 and z.max() < 0.30
        assert 0.3 < sd.truth.phase[int(np.argmax(z))] < 0.7


def test_motion_is_smooth_starts_and_ends_at_rest_and_never_stops_between():
    for sd in pick_and_place_with_truth(20, seed=6):
        speed = np.linalg.norm(np.diff(sd.truth.states, axis=0), axis=1) * CFG.rate_hz
        assert speed.max() < 1.5                              # m/s: no jumps, a human pace
        assert speed[0] < 0.1 and speed[-1] < 0.1             # minimum-jerk ends
        n = len(speed)
        # the submovements overlap: the gripper slows at the retreat and approach points but keeps
        # moving
        assert speed[n // 5:-n // 5].min() > 0.02


def test_world_axis_offsets_ignoring_yaw_are_off_by_centimetres():
    """
    What a frame-less heuristic sees.

    Start - A's origin in world axes spreads over the yaw circle.
    """
    sds = pick_and_place_with_truth(40, seed=12, region='any')
    start_world = np.array([sd.truth.states[0] - sd.truth.frames['object_a'].b for sd in sds])
    end_world = np.array([sd.truth.states[-1] - sd.truth.frames['object_b'].b for sd in sds])
    for rel, offset in ((start_world, CFG.start_offset), (end_world, CFG.end_offset)):
        miss = np.linalg.norm(rel[:, :2] - rel[:, :2].mean(axis=0), axis=1)
        assert np.mean(miss) > 0.6 * np.linalg.norm(offset[:2]) > 0.03


def test_motion_draws_and_nominal_motion():
    nominal = nominal_pick_place_motion()
    assert np.allclose(nominal.retreat, np.add(CFG.start_offset, CFG.retreat))
    assert np.allclose(nominal.approach, np.add(CFG.end_offset, CFG.approach))
    assert nominal.lift == pytest.approx(np.mean(CFG.lift)) and np.allclose(
        nominal.knots, CFG.knots)
    draws = [sample_pick_place_motion(np.random.default_rng(i)) for i in range(300)]
    grasp = np.array([m.grasp for m in draws])
    assert np.allclose(grasp.mean(axis=0), CFG.start_offset, atol=0.002)
    assert np.allclose(grasp.std(axis=0), CFG.offset_jitter, rtol=0.15)
    knots = np.array([m.knots for m in draws])
    assert np.all(knots[:, 0] == 0) and np.all(knots[:, -1] == 1)
    assert np.all(np.abs(knots - CFG.knots) <= CFG.knot_jitter) and np.ptp(
        knots[:, 1]) > CFG.knot_jitter
    lifts = [m.lift for m in draws]
    assert CFG.lift[0] <= min(lifts) and max(lifts) <= CFG.lift[1]
    # the path is the keyframe path through the keypoints mapped to the world
    frames = pick_and_place_scene(np.random.default_rng(0))
    s = np.linspace(0, 1, 7)
    points = [
        frames['object_a'].to_world(nominal.grasp), frames['object_a'].to_world(nominal.retreat),
        frames['object_b'].to_world(nominal.approach), frames['object_b'].to_world(nominal.place)
    ]
    want = keyframe_path(s, nominal.knots, points, [0.0, nominal.lift, 0.0], CFG.overlap)
    assert np.allclose(pick_and_place_path(frames, s, nominal), want, atol=1e-15)


def test_keyframe_path_with_overlapping_submovements():
    knots = np.array([0.0, 0.3, 0.7, 1.0])
    values = np.array([[0.0, 0.0, 0.0], [-0.1, 0.0, 0.1], [0.4, 0.3, 0.1], [0.45, 0.3, 0.0]])
    s = np.linspace(0, 1, 20001)
    plain = keyframe_path(s, knots, values, lift=[0.0, 0.05, 0.0])
    assert np.array_equal(keyframe_path(s, knots, values, [0.0, 0.05, 0.0], overlap=0.0), plain)
    path = keyframe_path(s, knots, values, lift=[0.0, 0.05, 0.0], overlap=0.05)
    assert np.allclose(path[0], values[0]) and np.allclose(path[-1], values[-1])
    vel = np.linalg.norm(np.diff(path, axis=0), axis=1) / (s[1] - s[0])
    assert vel[0] < 1e-3 and vel[-1] < 1e-3
    # rounds the interior keyframes (passes near, does not stop there) ...
    for v in values[1:3]:
        assert 0.0 < np.linalg.norm(path - v, axis=1).min() < 0.03
    assert vel[2000:-2000].min() > 0.05
    assert np.linalg.norm(path[np.searchsorted(s, knots[1:3])] - values[1:3], axis=1).max() > 1e-3
    # superposition: the sum of the three minimum-jerk submovements (first and last clipped at 0
    # and 1)
    spans = [(0.0, 0.35), (0.25, 0.75), (0.65, 1.0)]
    parts = sum(
        minimum_jerk(np.clip((s - a) / (b - a), 0, 1))[:, None] * d
        for (a, b), d in zip(spans, np.diff(values, axis=0)))
    lift = 0.05 * height_bump(np.clip((s - 0.25) / 0.5, 0, 1))
    assert np.allclose(path, values[0] + parts + lift[:, None] * [0, 0, 1], atol=1e-12)
    with pytest.raises(ValueError, match='overlap'):
        keyframe_path(s, knots, values, overlap=-0.01)


def test_timing_durations_rates_and_lengths():
    demos = pick_and_place(30, seed=2)
    lengths = [len(d.times) for d in demos]
    assert len(set(lengths)) > 10
    assert min(lengths) >= 2.5 * CFG.rate_hz and max(lengths) <= 4.0 * CFG.rate_hz + 2
    for d in demos:
        dt = np.diff(d.times)
        assert np.all(dt > 0)
        assert np.allclose(dt, 1.0 / CFG.rate_hz)
        assert 2.5 - 0.02 <= d.duration <= 4.0 + 0.02


def test_time_warp_is_monotone_and_varies_per_demo():
    u = np.linspace(0, 1, 1001)
    rng = np.random.default_rng(0)
    for c1, c2 in rng.uniform(-0.49, 0.49, (200, 2)):
        s = time_warp(u, c1, c2)
        assert s[0] == 0.0 and abs(s[-1] - 1.0) < 1e-12
        assert np.all(np.diff(s) > 0)
    assert np.allclose(time_warp(u, 0.0, 0.0), u)
    # the same scene, two demos: the phase at which the peak is reached differs
    frames = pick_and_place_scene(np.random.default_rng(4))
    peaks = [pick_and_place_demo(np.random.default_rng(i), frames).truth for i in range(10)]
    peak_phase = [d.phase[np.argmax(d.states[:, 2])] for d in peaks]
    assert np.ptp(peak_phase) > 0.03
    with pytest.raises(ValueError, match='warp'):
        pick_and_place_demo(np.random.default_rng(0), frames, config=PickPlaceConfig(warp=0.6))


def test_blend_profiles():
    s = np.linspace(0, 1, 101)
    m, b = minimum_jerk(s), height_bump(s)
    assert m[0] == 0 and m[-1] == 1 and abs(m[50] - 0.5) < 1e-12 and np.all(np.diff(m) >= 0)
    assert b[0] == 0 and b[-1] == 0 and abs(b[50] - 1.0) < 1e-12


def test_sensor_noise_level():
    sds = pick_and_place_with_truth(10, seed=9)
    resid = np.concatenate([sd.demo.states - sd.truth.states for sd in sds])
    assert abs(resid.mean()) < 2e-4
    assert 0.9 * CFG.noise_std < resid.std() < 1.1 * CFG.noise_std
    quiet = pick_and_place_with_truth(2, seed=9, config=PickPlaceConfig(noise_std=0.005))
    r = np.concatenate([sd.demo.states - sd.truth.states for sd in quiet])
    assert 0.0045 < r.std() < 0.0055
    for sd in sds:
        assert np.array_equal(sd.demo.times, sd.truth.times) and sd.demo.frames == sd.truth.frames


def test_motion_ignores_distractors():
    frames = pick_and_place_scene(np.random.default_rng(0), n_distractors=2)
    moved = dict(frames)
    moved['distractor_1'] = frames['distractor_2']
    moved['distractor_2'] = frames['distractor_1']
    a = pick_and_place_demo(np.random.default_rng(1), frames)
    b = pick_and_place_demo(np.random.default_rng(1), moved)
    assert np.array_equal(a.demo.states, b.demo.states)
    # ... but not the objects: moving B moves the end
    moved['object_b'] = frames['distractor_1']
    c = pick_and_place_demo(np.random.default_rng(1), moved)
    assert np.linalg.norm(c.demo.states[-1] - a.demo.states[-1]) > 0.05


def test_extrapolation_split():
    train, test, truth = extrapolation_split_with_truth(seed=4, n_train=6, n_distractors=2)
    assert len(train) == 6 and test.name == 'test' and truth.name == 'test_truth'
    for d in train:
        assert d.frames['object_a'].b[1] < 0 and d.frames['object_b'].b[1] < 0
        assert len(d.frames) == 4
    assert max(test.frames['object_a'].b[1], test.frames['object_b'].b[1]) > 0.10
    assert 0.9e-3 < np.std(test.states - truth.states) < 1.1e-3
    for seed in range(20):
        _, t, _ = extrapolation_split_with_truth(seed=seed, n_train=2)
        assert max(t.frames['object_a'].b[1],
                   t.frames['object_b'].b[1]) > CFG.split_y + CFG.test_margin


# -- the embedded sample data ---------------------------------------------------------------

def test_embedded_sample_data_is_the_documented_extrapolation_split():
    from tp_promp_ros.datasets.sample_data import load_sample_demos
    from tp_promp_ros.datasets.sample_data import read_sample_demos
    from tp_promp_ros.datasets.sample_data import sample_data_path
    train, test = load_sample_demos()
    truth = read_sample_demos()[2]
    assert len(train) == 8 and [d.name for d in train] == [f'demo_{i}' for i in range(8)]
    assert test.name == 'test' and truth.name == 'test_truth'
    assert sample_data_path().read_bytes()[:2] == b'PK' and len(
        sample_data_path().read_bytes()) < 64 * 1024
    for d in train:
        assert list(d.frames) == ['object_a', 'object_b']
        assert d.frames['object_a'].b[1] < 0 and d.frames['object_b'].b[1] < 0
        assert 75 <= len(d.times) <= 121
    assert max(test.frames['object_a'].b[1], test.frames['object_b'].b[1]) > 0.10
    assert np.array_equal(truth.times, test.times) and truth.frames == test.frames
    assert 0.8e-3 < np.std(test.states - truth.states) < 1.2e-3
    # the file is what bench/make_sample_data.py makes: the generator at the stored seed
    with np.load(sample_data_path().open('rb'), allow_pickle=False) as data:
        seed = int(data['seed'][0])
        assert 'make_sample_data.py' in str(data['description'])
    g_train, g_test, g_truth = extrapolation_split_with_truth(seed, n_train=8)
    assert all(
        np.allclose(a.states, b.states) and np.allclose(a.times, b.times)
        for a, b in zip(train, g_train))
    assert np.allclose(test.states, g_test.states) and np.allclose(truth.states, g_truth.states)
    assert np.allclose(test.frames['object_b'].matrix(), g_test.frames['object_b'].matrix())


def test_sample_format_round_trip_and_bad_files(tmp_path):
    from tp_promp_ros.core.errors import TPProMPError
    from tp_promp_ros.datasets.sample_data import load_sample_demos
    from tp_promp_ros.datasets.sample_data import read_sample_demos
    from tp_promp_ros.datasets.sample_data import save_sample_demos
    train, test, truth = extrapolation_split_with_truth(1, n_train=3, n_distractors=1)
    path = tmp_path / 's.npz'
    save_sample_demos(path, train, test, truth, seed=1, description='x')
    r_train, r_test, r_truth = read_sample_demos(path)
    assert [d.name for d in r_train] == ['demo_0', 'demo_1', 'demo_2']
    assert list(r_test.frames) == ['object_a', 'object_b', 'distractor_1']
    assert np.array_equal(r_truth.states, truth.states) and np.array_equal(
        r_test.times, test.times)
    assert np.allclose(r_test.frames['distractor_1'].A, test.frames['distractor_1'].A)
    assert len(load_sample_demos(path)) == 2
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(path.read_bytes()[:200])
    with pytest.raises(TPProMPError, match='unreadable'):
        read_sample_demos(bad)
    with pytest.raises(TPProMPError, match='unreadable'):
        read_sample_demos(tmp_path / 'missing.npz')
    with pytest.raises(TPProMPError, match='times'):
        save_sample_demos(tmp_path / 'y.npz', train, test, train[0], seed=1)
