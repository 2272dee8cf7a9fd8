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
Realistic recordings.

Sizes, rates, repeated stamps, rests, noise levels, truth, reproducibility, bags.
"""

from msg_adapters.bags import TYPESTORE
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from tp_promp_ros.core.metrics import rotation_angle
from tp_promp_ros.datasets.realistic import export_stamps
from tp_promp_ros.datasets.realistic import REALISTIC
from tp_promp_ros.datasets.realistic import realistic_recordings
from tp_promp_ros.datasets.realistic import realistic_split
from tp_promp_ros.datasets.realistic import REALISTIC_TASKS
from tp_promp_ros.datasets.realistic import RealisticConfig
from tp_promp_ros.datasets.realistic import write_recording_bags


def _runs(times):
    """Lengths of the runs of equal stamps, in order."""
    edges = np.flatnonzero(np.diff(times) != 0) + 1
    return np.diff(np.concatenate([[0], edges, [len(times)]]))


@pytest.mark.parametrize('task', REALISTIC_TASKS)
def test_sizes_rates_stamps_and_truth(task):
    sp = realistic_split(task, seed=3, n_train=8, n_test=2)
    assert [r.name for r in sp.train] == [f'demo_{i}' for i in range(8)]
    assert [r.name for r in sp.test] == ['test_0', 'test_1']
    assert 10.0 <= sp.rate_hz <= 15.0
    rest = int(round(REALISTIC.max_rest * sp.rate_hz))
    for r in sp.train + sp.test:
        n = len(r.times)
        assert 20 <= n <= 40 + 2 * rest
        assert r.times[0] == 0.0 and np.all(np.diff(r.times) >= 0)
        # the export keeps the true first and last instant; its stamps lie on the reference grid
        assert r.times[-1] == pytest.approx(r.truth.times[-1], abs=1e-12)
        assert np.allclose(r.times * sp.rate_hz, np.round(r.times * sp.rate_hz), atol=1e-9)
        assert np.allclose(np.diff(r.truth.times), 1.0 / sp.rate_hz)
        assert r.truth.name == f'{r.name}_truth' and r.states.shape == r.truth.states.shape
        assert set(r.frames) == set(r.truth.frames)
    # every recording of the set repeats stamps, in runs of 2 or more
    runs = [_runs(r.times) for r in sp.train]
    assert all(r.repeated > 0 for r in sp.train)
    assert max(run.max() for run in runs) >= 3


def test_tracker_noise_levels_and_frame_errors():
    recs = realistic_recordings('pouring', 8, seed=0)
    pos = np.concatenate([r.states[:, :3] - r.truth.states[:, :3] for r in recs])
    assert pos.std() == pytest.approx(REALISTIC.position_noise, rel=0.15)
    angles = np.concatenate([rotation_angle(r.states[:, 3:], r.truth.states[:, 3:]) for r in recs])
    # the angle of a rotation vector with N(0, s^2) per axis has rms sqrt(3) s
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(
        np.sqrt(3) * np.radians(REALISTIC.orientation_noise_deg), rel=0.15)
    frame_err = np.array([r.frames[f].b - r.truth.frames[f].b for r in recs for f in r.frames])
    assert frame_err.std() == pytest.approx(REALISTIC.frame_noise[0], rel=0.35)
    # noise-free config: states and frames are the truth
    clean = realistic_recordings('pouring', 2, seed=0, config=RealisticConfig(
        position_noise=0.0, orientation_noise_deg=0.0, frame_noise=(0.0, 0.0)))
    for r in clean:
        assert np.allclose(r.states, r.truth.states)
        assert all(np.allclose(r.frames[f].matrix(), r.truth.frames[f].matrix()) for f in r.frames)


def test_little_rest_at_the_ends():
    """
    At most max_rest s (one sample at 10 - 15 Hz) stands still at either end.

    Then the gripper moves.
    """
    for task in REALISTIC_TASKS:
        for r in realistic_recordings(task, 6, seed=1):
            still = np.linalg.norm(np.diff(r.truth.states[:, :3], axis=0), axis=1) < 1e-12
            rest = int(round(REALISTIC.max_rest * 15.0))
            assert not still[rest] and not still[-1 - rest], (task, r.name)


def test_export_stamps_staircase():
    # no warp: one stamp per sample, the true times
    assert np.allclose(export_stamps(25, 12.0, 0.0, 0.0), np.arange(25) / 12.0)
    # a warp flatter than 1 near the start repeats stamps there and skips reference instants later
    t = export_stamps(30, 10.0, -0.6, 0.0)
    steps = np.round(np.diff(t) * 10.0).astype(int)
    assert np.all(steps[:5] <= 1) and (steps[:5] == 0).sum() >= 2
    assert steps[-5:].max() >= 2 and t[0] == 0.0 and t[-1] == pytest.approx(2.9)
    with pytest.raises(ValueError, match='stamp_warp'):
        RealisticConfig(stamp_warp=1.0)
    with pytest.raises(ValueError, match='task must be one of'):
        realistic_recordings('juggling', 3)


def test_same_seed_same_recordings():
    a, b, c = (realistic_split('shooting', seed=s) for s in (4, 4, 5))
    for ra, rb in zip(a.train + a.test, b.train + b.test):
        assert np.array_equal(ra.times, rb.times) and np.array_equal(ra.states, rb.states)
        assert ra.frames == rb.frames
    assert not np.array_equal(a.train[0].states[0], c.train[0].states[0])


def test_bags_hold_every_sample_with_its_stamp(tmp_path):
    recs = realistic_recordings('pick_place', 3, seed=2)
    paths = write_recording_bags(recs, tmp_path)
    assert [p.name for p in paths] == ['demo_0', 'demo_1', 'demo_2']
    for rec, path in zip(recs, paths):
        with Reader(path) as reader:
            conns = {c.topic: c for c in reader.connections}
            assert set(conns) == {'/gripper/pose', '/object_a/pose', '/object_b/pose'}
            msgs = [TYPESTORE.deserialize_cdr(raw, c.msgtype)
                    for c, _, raw in reader.messages(connections=[conns['/gripper/pose']])]
        stamps = np.array([m.header.stamp.sec * 1e9 + m.header.stamp.nanosec for m in msgs])
        assert len(msgs) == len(rec.times)
        assert np.allclose((stamps - stamps[0]) / 1e9, rec.times, atol=1e-9)
        # equal stamps are written as they are; within a run the samples may come in any order
        got = sorted((round(t, 6), m.pose.position.x) for t, m in zip(rec.times, msgs))
        assert np.allclose([x for _, x in got],
                           [x for _, x in sorted(zip(np.round(rec.times, 6), rec.states[:, 0]))])


def _halfway(times, states):
    """Return the time the gripper has covered half its path length, linearly interpolated."""
    steps = np.linalg.norm(np.diff(states[:, :3], axis=0), axis=1)
    covered = np.concatenate([[0.0], np.cumsum(steps)])
    return float(np.interp(0.5 * covered[-1], covered, times))


def test_an_aligned_export_stamps_every_recording_onto_one_reference():
    config = RealisticConfig(export='aligned')
    warped, aligned = (realistic_split('pick_place', seed=6, n_train=6, n_test=2, config=c)
                       for c in (REALISTIC, config))
    recordings = aligned.train + aligned.test
    for w, a in zip(warped.train + warped.test, recordings):  # the same recordings, restamped
        assert np.array_equal(w.states, a.states) and w.frames == a.frames
        assert np.array_equal(w.truth.times, a.truth.times)
    reference = [r for r in aligned.train if np.allclose(r.times, r.truth.times)]
    assert len(reference) >= 1
    n_ref, span = len(reference[0].times), reference[0].times[-1]
    for r in recordings:  # held-out ones too: onto the training set's reference
        assert r.times[0] == 0.0 and r.times[-1] == pytest.approx(span, abs=1e-12)
        assert np.all(np.diff(r.times) >= 0)
        assert np.allclose(r.times * aligned.rate_hz, np.round(r.times * aligned.rate_hz))
        # at most n_ref distinct instants: a longer recording repeats stamps, a shorter skips
        assert r.repeated >= len(r.times) - n_ref
        if len(r.times) < n_ref:
            assert np.diff(r.times).max() * aligned.rate_hz > 1.5
    assert max(len(r.times) for r in recordings) > n_ref > min(len(r.times) for r in recordings)
    # the export undoes each recording's own timing: halfway along its path at about the same
    # stamp in all of them, where their true times spread with their durations
    at_stamps = [_halfway(r.times, r.truth.states) for r in recordings]
    at_true = [_halfway(r.truth.times, r.truth.states) for r in recordings]
    assert np.std(at_stamps) < 0.5 * np.std(at_true)
    with pytest.raises(ValueError, match='export must be one of'):
        RealisticConfig(export='dtw')
