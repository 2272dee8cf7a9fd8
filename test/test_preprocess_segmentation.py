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
Segmentation of raw recordings.

Glitch repair, cropping to the motion (hysteresis, minimum duration), splitting at rests.
"""

from dataclasses import replace

import numpy as np
import pytest

from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.errors import DemoError, TPProMPError
from tp_promp_ros.core.preprocess import (find_glitches, gripper_speed, repair_glitches,
                                          Segmentation)
from tp_promp_ros.datasets.realistic import REALISTIC, realistic_recordings, REALISTIC_TASKS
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
    np.testing.assert_allclose(
        v[5:-5], np.hypot(0.5, t[5:-5]), atol=1e-12
    )  # central: exact for a parabola


def boundary_gaps(recordings):
    """
    Measure how far the cropped motion's ends lie from the planted rest poses.

    Distances (m) between the noise-free positions at the cropped motion's first / last sample
    and the planted rest poses: how much motion a late boundary loses (or how much rest an early
    one keeps).
    """
    gaps = []
    for rec in recordings:
        demo, _ = SEG.repair(rec.raw.trajectory)
        (segment,) = SEG.segments(demo)
        clean = rec.truth.clean
        gaps += [np.linalg.norm(clean[segment.start] - clean[rec.truth.onset]),
                 np.linalg.norm(clean[segment.stop - 1] - clean[rec.truth.stop - 1])]
    return np.array(gaps)


def test_planted_onsets_and_ends_found_within_a_few_samples_and_a_millimetre():
    # 0.5 mm noise at 30 Hz, rests of 0.5-1.5 s, 2 glitches per recording.  The motion leaves and
    # reaches its rests with zero acceleration (minimum jerk), so its first samples move less than
    # the noise: a boundary may be placed up to 3 samples off, but the motion lost there is well
    # below 1 mm.
    recs = raw_pick_and_place(
        40, seed=21, n_glitches=2, config=replace(DEFAULT_CONFIG, noise_std=0.0005)
    )
    starts, stops = boundary_errors(recs)
    assert np.abs(starts).max() <= 3 and np.abs(stops).max() <= 3
    assert np.mean(np.abs(starts) <= 2) >= 0.9 and np.mean(np.abs(stops) <= 2) >= 0.9
    assert boundary_gaps(recs).max() < 0.001
    # The generator's default 1 mm noise: the speed alone is then 3-11 samples late (its rise is
    # buried in the noise), the departure fit keeps almost all within 3 samples, and every
    # boundary within 2 mm of the rest.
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


def test_runs_of_two_and_spikes_one_apart_are_found_a_step_is_not_a_spike():
    t = np.arange(60) / 30.0
    x = np.random.default_rng(9).normal(0.0, 0.001, (60, 3))
    x[5:7] += [0.0, 0.05, 0.0]                                        # a run of 2
    x[20] += [0.03, 0.0, 0.0]  # two spikes, one good sample between
    x[22] += [0.0, 0.0, -0.03]
    x[40:] += [0.05, 0.0, 0.0]  # jumps away and stays: a re-lock, kept
    assert find_glitches(t, x).tolist() == [5, 6, 20, 22]
    x[45:48] += [0.0, 0.05, 0.0]  # a run of 3 is a motion, not a glitch
    assert find_glitches(t, x).tolist() == [5, 6, 20, 22]


def straight_with_a_dip(rate):
    """
    Return (times, positions) of a straight motion with a quick tilt.

    0.3 m/s along x, with a 10 cm dip and rise in z over 0.4 s at t = 1 s.
    """
    t = np.arange(0.0, 3.0 + 1e-9, 1.0 / rate)
    u = np.clip((t - 1.0) / 0.4, 0.0, 1.0)
    return t, np.stack([0.3 * t, 0.0 * t, -0.1 * np.sin(np.pi * u) ** 2], axis=1)


def test_the_rule_is_time_scaled_the_same_at_10_and_120_hz():
    """
    Glitch rule: time-scaled alike at 10, 15, 30 and 120 Hz.

    What the motion explains is what it covers in about a sample interval: a quick dip is kept at
    every rate; a 3 cm jump across the motion is a spike at every rate; one along it only where
    the gripper moves much less than 3 cm per sample (a stamp off by one interval would explain
    it at 10 Hz).
    """
    for rate in (10.0, 15.0, 30.0, 120.0):
        t, x = straight_with_a_dip(rate)
        assert find_glitches(t, x).size == 0
        across, along = int(2.0 * rate), int(2.5 * rate)
        x[across] += [0.0, 0.03, 0.0]
        x[along] += [0.03, 0.0, 0.0]
        expected = [across, along] if rate == 120.0 else [across]
        assert find_glitches(t, x).tolist() == expected, rate


def at_120_hz(config=REALISTIC):
    """Return the realistic recordings' motions and durations, sampled 12 times as often."""
    return replace(
        config,
        samples=tuple(12 * n for n in config.samples),
        rate_hz=tuple(12 * r for r in config.rate_hz),
    )


def test_realistic_recordings_keep_every_sample():
    """
    No glitches planted, none found.

    Fast motions sampled at 10 - 15 Hz (up to 25 cm per sample, sharp turns and stops,
    DTW-export stamps) and the same at 120 Hz are kept as recorded, every task.
    """
    for task in REALISTIC_TASKS:
        recs = [r for seed in range(10) for r in realistic_recordings(task, 6, seed=seed)]
        recs += [
            r
            for seed in range(2)
            for r in realistic_recordings(task, 6, seed=seed, config=at_120_hz())
        ]
        for rec in recs:
            demo = rec.demo()
            repaired, found = repair_glitches(demo)
            assert found.size == 0, (task, rec.name, found)
            assert repaired is demo


def test_spikes_planted_in_realistic_recordings():
    """
    Two 5 cm spikes in random directions per recording.

    At 120 Hz each is found and nothing else.  At 10 - 15 Hz the gripper moves up to 25 cm per
    sample and turns or stops within one: a spike there is found where it leaves the motion by
    more than the motion explains (35 - 68 % of them per task here), and a genuine sample is
    changed only next to a spike not found (0 - 0.8 % of the spikes here).
    """
    rng = np.random.default_rng(5)
    for task in REALISTIC_TASKS:
        planted_total, found_total, others = 0, 0, 0
        for config, seeds in ((REALISTIC, range(20)), (at_120_hz(), range(2))):
            for rec in (
                r
                for seed in seeds
                for r in realistic_recordings(task, 6, seed=seed, config=config)
            ):
                demo = rec.demo()
                planted = np.sort(rng.choice(np.arange(1, len(demo.times) - 1), 2, replace=False))
                kicks = rng.normal(size=(2, 3))
                x = demo.states[:, :3].copy()
                x[planted] += 0.05 * kicks / np.linalg.norm(kicks, axis=1, keepdims=True)
                found = find_glitches(demo.times, x)
                if config is not REALISTIC:
                    assert found.tolist() == planted.tolist(), (task, rec.name)
                    continue
                planted_total += 2
                found_total += len(np.intersect1d(found, planted))
                others += len(np.setdiff1d(found, planted))
        assert found_total >= 0.3 * planted_total and others <= 0.02 * planted_total, (
            task,
            found_total,
            others,
        )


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
    """
    Record A -> B, rest, B -> A, rest, A -> B with 1 mm noise.

    Returns (times, states, planted (onset, stop) per motion).
    """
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
    # 0.2 s planted rests: with the motions' slow ends the speed stays below rest_threshold for
    # ~0.4 s.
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
    with pytest.raises(
        DemoError, match=r"demo 'twitch', field 'states': no motion.*at least 0.5 s"
    ):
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
    """
    Realistic recordings (0 - 0.1 s rests, 10 - 15 Hz, DTW-export stamps): kept whole, every task.

    The same motion with a planted 1 s rest at one end is cropped at that end only.
    """
    for task in REALISTIC_TASKS:
        for rec in realistic_recordings(task, 8, seed=12):
            demo = rec.demo()
            cropped = SEG.crop(demo)
            np.testing.assert_array_equal(cropped.times, demo.times)
    rec = raw_pick_and_place(1, seed=8, pause=(1.0, 1.0))[0]
    motion = rec.truth.clean[rec.truth.onset:]                  # the motion, then the 1 s rest
    demo = Demo(
        np.arange(len(motion)) / 30.0,
        motion + np.random.default_rng(8).normal(0, 0.001, motion.shape),
    )
    (segment,) = SEG.segments(demo)
    assert segment.start == 0 and abs(segment.stop - (rec.truth.stop - rec.truth.onset)) <= 4
    reversed_demo = Demo(demo.times, demo.states[::-1])
    (segment,) = SEG.segments(reversed_demo)
    moving = rec.truth.stop - rec.truth.onset
    assert segment.stop == len(demo.times) and abs(segment.start - (len(demo.times) - moving)) <= 4
