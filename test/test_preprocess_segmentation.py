"""Segmentation: glitch repair, cropping to the motion (hysteresis, minimum duration), splitting at rests."""

from dataclasses import replace

import numpy as np
import pytest

from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.errors import DemoError, TPProMPError
from tp_promp_ros.core.preprocess import Segmentation, gripper_speed, repair_glitches
from tp_promp_ros.datasets.realistic import REALISTIC_TASKS, realistic_recordings
from tp_promp_ros.datasets.recordings import raw_pick_and_place
from tp_promp_ros.datasets.synthetic import DEFAULT_CONFIG

SEG = Segmentation()


def boundary_errors(recordings):
    """(start errors, stop errors) in samples of the cropped motion against the planted one."""
    starts, stops = [], []
    for rec in recordings:
        demo, _ = SEG.repair(rec.raw.trajectory)
        (segment,) = SEG.segments(demo)
        starts.append(segment.start - rec.truth.onset)
        stops.append(segment.stop - rec.truth.stop)
    return np.array(starts), np.array(stops)


def test_speed_is_the_central_difference_over_the_window():
    t = np.arange(50) / 25.0
    x = np.stack([0.3 * t, -0.4 * t, 0 * t], axis=1)                  # 0.5 m/s in a straight line
    np.testing.assert_allclose(gripper_speed(t, x, window=0.2), 0.5, atol=1e-12)
    x[:, 2] = 0.5 * t ** 2                                            # plus 1 m/s^2 upwards
    v = gripper_speed(t, x, window=0.2)
    np.testing.assert_allclose(v[5:-5], np.hypot(0.5, t[5:-5]), atol=1e-12)   # central: exact for a parabola


def boundary_gaps(recordings):
    """Distances (m) between the noise-free positions at the cropped motion's first / last sample and the planted
    rest poses: how much motion a late boundary loses (or how much rest an early one keeps)."""
    gaps = []
    for rec in recordings:
        demo, _ = SEG.repair(rec.raw.trajectory)
        (segment,) = SEG.segments(demo)
        clean = rec.truth.clean
        gaps += [np.linalg.norm(clean[segment.start] - clean[rec.truth.onset]),
                 np.linalg.norm(clean[segment.stop - 1] - clean[rec.truth.stop - 1])]
    return np.array(gaps)


def test_planted_onsets_and_ends_found_within_a_few_samples_and_a_millimetre():
    # 0.5 mm noise at 30 Hz, rests of 0.5-1.5 s, 2 glitches per recording.  The motion leaves and reaches its
    # rests with zero acceleration (minimum jerk), so its first samples move less than the noise: a boundary
    # may be placed up to 3 samples off, but the motion lost there is well below 1 mm.
    recs = raw_pick_and_place(40, seed=21, n_glitches=2, config=replace(DEFAULT_CONFIG, noise_std=0.0005))
    starts, stops = boundary_errors(recs)
    assert np.abs(starts).max() <= 3 and np.abs(stops).max() <= 3
    assert np.mean(np.abs(starts) <= 2) >= 0.9 and np.mean(np.abs(stops) <= 2) >= 0.9
    assert boundary_gaps(recs).max() < 0.001
    # The generator's default 1 mm noise: the speed alone is then 3-11 samples late (its rise is buried in the
    # noise), the departure fit keeps almost all within 3 samples, and every boundary within 2 mm of the rest.
    recs = raw_pick_and_place(40, seed=22)
    starts, stops = boundary_errors(recs)
    assert np.mean(np.abs(starts) <= 3) >= 0.95 and np.abs(starts).max() <= 5
    assert np.mean(np.abs(stops) <= 3) >= 0.95 and np.abs(stops).max() <= 5
    assert boundary_gaps(recs).max() < 0.002


def test_abrupt_start_at_constant_speed_found_within_two_samples():
    rng = np.random.default_rng(3)
    t = np.arange(120) / 30.0
    for onset in (25, 31, 40):
        moving = np.clip(t - t[onset], 0.0, t[90] - t[onset])
        x = np.stack([0.2 * moving, 0 * t, 0 * t], axis=1) + rng.normal(0.0, 0.001, (120, 3))
        (segment,) = SEG.segments(Demo(t, x, {}, 'step'))
        assert abs(segment.start - onset) <= 2 and abs(segment.stop - 91) <= 2


def test_glitches_are_found_exactly_and_repaired_to_the_noise_level():
    for rec in raw_pick_and_place(10, seed=4, n_glitches=3, glitch_size=0.05):
        repaired, found = repair_glitches(rec.raw.trajectory)
        assert found.tolist() == rec.truth.glitches.tolist()
        err = np.linalg.norm(repaired.states - rec.truth.clean, axis=1)
        assert err[found].max() < 5 * DEFAULT_CONFIG.noise_std          # was 50 mm
        clean = np.setdiff1d(np.arange(len(err)), found)
        np.testing.assert_array_equal(repaired.states[clean], rec.raw.states[clean])


def test_a_glitch_at_rest_is_not_a_motion_even_unrepaired():
    rec = raw_pick_and_place(1, seed=5, pause=(1.5, 1.5))[0]
    states = rec.raw.states.copy()
    states[10] += [0.05, 0.0, 0.0]                                    # in the first rest
    demo = Demo(rec.raw.times, states, {}, 'glitchy')
    (segment,) = Segmentation(glitch_threshold=None).segments(demo)   # too short to be a motion
    assert abs(segment.start - rec.truth.onset) <= 2
    assert SEG.repair(demo)[1].tolist() == [10]


def test_crop_keeps_the_motion_and_its_times():
    rec = raw_pick_and_place(1, seed=6)[0]
    demo = rec.raw.trajectory
    cropped = SEG.crop(demo)
    (segment,) = SEG.segments(demo)
    np.testing.assert_array_equal(cropped.times, demo.times[segment.start:segment.stop])
    np.testing.assert_array_equal(cropped.states, demo.states[segment.start:segment.stop])
    assert cropped.name == demo.name


def three_motions(rest_s, seed=7):
    """A -> B, rest, B -> A, rest, A -> B with 1 mm noise; (times, states, planted (onset, stop) per motion)."""
    rec = raw_pick_and_place(1, seed=seed, pause=(1.0, 1.0))[0]
    motion = rec.truth.clean[rec.truth.onset:rec.truth.stop]
    rest = int(round(rest_s * 30))
    pieces, bounds, n = [np.repeat(motion[:1], 30, axis=0)], [], 30
    for k, m in enumerate((motion, motion[::-1], motion)):
        bounds.append((n, n + len(m)))
        pieces += [m, np.repeat(m[-1:], rest if k < 2 else 30, axis=0)]
        n += len(m) + (rest if k < 2 else 30)
    clean = np.vstack(pieces)
    noisy = clean + np.random.default_rng(seed).normal(0.0, 0.001, clean.shape)
    return np.arange(len(clean)) / 30.0, noisy, bounds


def test_split_at_rests_finds_each_planted_motion():
    times, states, bounds = three_motions(rest_s=1.0)
    demos = SEG.split(Demo(times, states, {}, 'session'))
    assert [d.name for d in demos] == ['session/0', 'session/1', 'session/2']
    for d, (onset, stop) in zip(demos, bounds):
        assert abs(np.searchsorted(times, d.times[0]) - onset) <= 2
        assert abs(np.searchsorted(times, d.times[-1]) + 1 - stop) <= 2


def test_rests_shorter_than_min_rest_are_bridged():
    # 0.2 s planted rests: with the motions' slow ends the speed stays below rest_threshold for ~0.4 s.
    times, states, bounds = three_motions(rest_s=0.2)
    demo = Demo(times, states, {}, 'hurried')
    (segment,) = SEG.segments(demo)
    assert abs(segment.start - bounds[0][0]) <= 2 and abs(segment.stop - bounds[-1][1]) <= 2
    assert len(Segmentation(min_rest=0.2).segments(demo)) == 3


def test_short_twitch_is_not_a_motion_and_no_motion_is_a_named_error():
    t = np.arange(150) / 30.0
    x = np.zeros((150, 3))
    x[60:66, 0] = 0.2 * np.sin(np.linspace(0, np.pi, 6)) * 0.1      # 0.2 s there and back
    demo = Demo(t, x, {}, 'twitch')
    with pytest.raises(DemoError, match=r"demo 'twitch', field 'states': no motion.*at least 0.5 s"):
        SEG.segments(demo)
    assert len(Segmentation(min_duration=0.1).segments(demo)) == 1
    still = Demo(t, np.random.default_rng(0).normal(0.0, 0.001, (150, 3)), {}, 'still')
    with pytest.raises(DemoError, match=r"demo 'still', field 'states': no motion"):
        SEG.crop(still)


def test_bad_settings_are_rejected():
    with pytest.raises(TPProMPError, match='rest_threshold < threshold'):
        Segmentation(threshold=0.02, rest_threshold=0.03)
    with pytest.raises(TPProMPError, match='min_rest must be >= 0'):
        Segmentation(min_rest=-1.0)
    with pytest.raises(TPProMPError, match='glitch_threshold'):
        Segmentation(glitch_threshold=0.0)


def test_a_recording_moving_from_its_first_sample_is_not_cropped():
    """Realistic recordings (0 - 0.1 s rests, 10 - 15 Hz, DTW-export stamps): kept whole, every task;
    the same motion with a planted 1 s rest at one end is cropped at that end only."""
    for task in REALISTIC_TASKS:
        for rec in realistic_recordings(task, 8, seed=12):
            demo = rec.demo()
            cropped = SEG.crop(demo)
            np.testing.assert_array_equal(cropped.times, demo.times)
    rec = raw_pick_and_place(1, seed=8, pause=(1.0, 1.0))[0]
    motion = rec.truth.clean[rec.truth.onset:]                  # the motion, then the 1 s rest
    demo = Demo(np.arange(len(motion)) / 30.0, motion + np.random.default_rng(8).normal(0, 0.001, motion.shape))
    (segment,) = SEG.segments(demo)
    assert segment.start == 0 and abs(segment.stop - (rec.truth.stop - rec.truth.onset)) <= 4
    reversed_demo = Demo(demo.times, demo.states[::-1])
    (segment,) = SEG.segments(reversed_demo)
    moving = rec.truth.stop - rec.truth.onset
    assert segment.stop == len(demo.times) and abs(segment.start - (len(demo.times) - moving)) <= 4
