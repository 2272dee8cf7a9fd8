"""The synthetic pick-and-place generator: reproducibility, scene regions, frame structure, timing, noise."""

import numpy as np
import pytest

from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.synthetic import (
    DEFAULT_CONFIG, PickPlaceConfig, extrapolation_split, extrapolation_split_with_truth, frame_yaw,
    height_bump, minimum_jerk, pick_and_place, pick_and_place_demo, pick_and_place_scene,
    pick_and_place_with_truth, time_warp,
)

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
        assert list(d.frames) == ['object_a', 'object_b', 'distractor_1', 'distractor_2', 'distractor_3']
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
    assert np.std(start_world_rel[:, :2], axis=0).min() > 1.5 * np.std(start_a[:, :2], axis=0).max()
    # The start is far from B's frame offset and the end far from A's: each end belongs to one frame.
    end_a = np.array([sd.truth.frames['object_a'].to_local(sd.truth.states[-1]) for sd in sds])
    assert np.linalg.norm(end_a - CFG.end_offset, axis=1).mean() > 0.15


def test_arc_is_lifted_to_the_peak_height_and_smooth():
    for sd in pick_and_place_with_truth(20, seed=5):
        z = sd.truth.states[:, 2]
        assert 0.195 <= z.max() <= 0.305
        k = int(np.argmax(z))
        assert 0.2 < sd.truth.phase[k] < 0.8
        assert z.max() > max(z[0], z[-1]) + 0.05
        # noise-free path: smooth, no sample-to-sample jumps beyond ~1.3 m/s * dt
        steps = np.linalg.norm(np.diff(sd.truth.states, axis=0), axis=1)
        assert steps.max() < 0.05
        # starts and ends at rest (minimum-jerk ends)
        assert steps[0] < 0.003 and steps[-1] < 0.003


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
    train, test = extrapolation_split(seed=4, n_train=6, n_distractors=2)
    train2, test2, truth = extrapolation_split_with_truth(seed=4, n_train=6, n_distractors=2)
    assert len(train) == 6 and test.name == 'test' and truth.name == 'test_truth'
    assert np.array_equal(test.states, test2.states)
    assert all(np.array_equal(a.states, b.states) for a, b in zip(train, train2))
    for d in train:
        assert d.frames['object_a'].b[1] < 0 and d.frames['object_b'].b[1] < 0
        assert len(d.frames) == 4
    assert max(test.frames['object_a'].b[1], test.frames['object_b'].b[1]) > 0.10
    assert 0.9e-3 < np.std(test.states - truth.states) < 1.1e-3
    for seed in range(20):
        _, t = extrapolation_split(seed=seed, n_train=2)
        assert max(t.frames['object_a'].b[1], t.frames['object_b'].b[1]) > CFG.split_y + CFG.test_margin


# -- the embedded sample data ---------------------------------------------------------------

def test_embedded_sample_data_is_the_documented_extrapolation_split():
    from tp_promp_ros.core.sample_data import load_sample_demos, load_sample_truth, sample_data_path
    train, test = load_sample_demos()
    truth = load_sample_truth()
    assert len(train) == 8 and [d.name for d in train] == [f'demo_{i}' for i in range(8)]
    assert test.name == 'test' and truth.name == 'test_truth'
    assert sample_data_path().read_bytes()[:2] == b'PK' and len(sample_data_path().read_bytes()) < 64 * 1024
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
    assert all(np.allclose(a.states, b.states) and np.allclose(a.times, b.times) for a, b in zip(train, g_train))
    assert np.allclose(test.states, g_test.states) and np.allclose(truth.states, g_truth.states)
    assert np.allclose(test.frames['object_b'].matrix(), g_test.frames['object_b'].matrix())


def test_sample_format_round_trip_and_bad_files(tmp_path):
    from tp_promp_ros.core.errors import TPProMPError
    from tp_promp_ros.core.sample_data import load_sample_demos, read_sample_demos, save_sample_demos
    train, test, truth = extrapolation_split_with_truth(1, n_train=3, n_distractors=1)
    path = tmp_path / 's.npz'
    save_sample_demos(path, train, test, truth, seed=1, description='x')
    r_train, r_test, r_truth = read_sample_demos(path)
    assert [d.name for d in r_train] == ['demo_0', 'demo_1', 'demo_2']
    assert list(r_test.frames) == ['object_a', 'object_b', 'distractor_1']
    assert np.array_equal(r_truth.states, truth.states) and np.array_equal(r_test.times, test.times)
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
