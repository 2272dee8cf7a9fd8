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

"""Resampling to a common time step: linear / cubic positions, slerp quaternions (x, y, z, w)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.errors import DemoError, TPProMPError
from tp_promp_ros.core.frames import continuous_quaternions, RigidTransform
from tp_promp_ros.core.preprocess import interpolate_states, PAPER_DT, resample, slerp
from tp_promp_ros.core.preprocess.resample import MAX_SAMPLES, step_range


def random_quats(rng, n):
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def angle_between(q, p):
    """Rotation angle (rad) between unit quaternions, rows of (..., 4)."""
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(q * p, axis=-1)), 0.0, 1.0))


def test_slerp_keeps_unit_norm_and_turns_at_constant_rate_along_the_short_arc():
    rng = np.random.default_rng(0)
    q0, q1 = random_quats(rng, 500), random_quats(rng, 500)
    u = rng.uniform(0.0, 1.0, 500)
    q = slerp(q0, q1, u)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    total = angle_between(q0, q1)
    assert total.max() <= np.pi + 1e-12  # the short arc: never more than 180 degrees
    np.testing.assert_allclose(angle_between(q0, q), u * total, atol=1e-7)
    np.testing.assert_allclose(angle_between(q, q1), (1.0 - u) * total, atol=1e-7)
    np.testing.assert_allclose(slerp(q0, q1, 0.0), q0, atol=1e-12)
    np.testing.assert_allclose(angle_between(slerp(q0, q1, 1.0), q1), 0.0, atol=1e-6)
    # Identical and antipodal (same rotation) ends: no 0/0, the rotation stays put.
    np.testing.assert_allclose(slerp(q0[:5], q0[:5], 0.3), q0[:5], atol=1e-12)
    np.testing.assert_allclose(angle_between(slerp(q0[:5], -q0[:5], 0.3), q0[:5]), 0.0, atol=1e-6)


def test_slerp_matches_scipy_rotation_slerp():
    rng = np.random.default_rng(1)
    keys = random_quats(rng, 2)
    u = np.linspace(0.0, 1.0, 11)
    expected = Slerp([0.0, 1.0], Rotation.from_quat(keys))(u).as_quat()  # scipy: (x, y, z, w) too
    np.testing.assert_allclose(angle_between(slerp(keys[0], keys[1], u), expected), 0.0, atol=1e-6)


def test_sign_continuous_flips_to_the_previous_hemisphere():
    q = np.array([[0, 0, 0, 1.0], [0, 0, 0.1, -0.995], [0, 0, 0.2, -0.98], [0, 0, 0.3, 0.954]])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    c = continuous_quaternions(q)
    assert np.all(np.einsum('ij,ij->i', c[1:], c[:-1]) > 0)
    np.testing.assert_allclose(np.abs(c), np.abs(q))
    np.testing.assert_allclose(c[0], q[0])


def test_linear_and_cubic_interpolation_reproduce_their_polynomials():
    t = np.sort(np.random.default_rng(2).uniform(0.0, 2.0, 30))
    new = np.linspace(t[0], t[-1], 101)
    line = np.stack([0.1 + 0.2 * t, -0.3 * t, 0.05 + 0 * t], axis=1)
    np.testing.assert_allclose(
        interpolate_states(t, line, new),
        np.stack([0.1 + 0.2 * new, -0.3 * new, 0.05 + 0 * new], axis=1),
        atol=1e-12,
    )
    cubic = np.stack([t**3, 1 - t**2, 0.5 * t], axis=1)
    np.testing.assert_allclose(
        interpolate_states(t, cubic, new, 'cubic'),
        np.stack([new**3, 1 - new**2, 0.5 * new], axis=1),
        atol=1e-9,
    )
    with pytest.raises(TPProMPError, match='one of'):
        interpolate_states(t, line, new, 'quadratic')
    with pytest.raises(TPProMPError, match='leave the sampled span'):
        interpolate_states(t, line, [t[-1] + 0.1])


def test_resample_onto_the_paper_step_keeps_frames_name_and_unit_quaternions():
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.02, 0.05, 80))  # uneven sampling, 2.4 s or so
    angle = 0.8 * (times - times[0])  # a steady turn about z, 0.8 rad/s
    quats = np.stack([0 * angle, 0 * angle, np.sin(angle / 2), np.cos(angle / 2)], axis=1)
    quats[::3] *= -1  # the same rotations, flipped signs
    states = np.hstack([np.stack([times, 2 * times, 0 * times], axis=1), quats])
    frames = {'object_a': RigidTransform(b=[0.5, 0.0, 0.0])}
    demo = Demo(times, states, frames, 'uneven')
    out = resample(demo)
    assert out.name == 'uneven' and out.frames == frames
    # equal steps from the first stamp to exactly the last: round(duration / 0.08) of them
    steps = round(demo.duration / PAPER_DT)
    assert len(out.times) == steps + 1 and out.times[0] == times[0] and out.times[-1] == times[-1]
    np.testing.assert_allclose(np.diff(out.times), demo.duration / steps, atol=1e-12)
    assert abs(demo.duration / steps - PAPER_DT) <= PAPER_DT / (2 * steps)
    np.testing.assert_allclose(
        out.states[:, :3], np.stack([out.times, 2 * out.times, 0 * out.times], axis=1), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.norm(out.states[:, 3:], axis=1), 1.0, atol=1e-12)
    # Slerp between samples of a constant-rate turn is exact: the angle at each new time.
    expected = 0.8 * (out.times - times[0])
    got = 2.0 * np.arctan2(out.states[:, 5], out.states[:, 6])
    np.testing.assert_allclose(np.angle(np.exp(1j * (got - expected))), 0.0, atol=1e-9)


def test_resample_keeps_the_whole_demo_and_its_first_and_last_states_exactly():
    """
    Resample durations that are no multiple of dt without dropping their tail.

    (The tail a grid of whole 0.08 s steps would drop is up to 0.08 s.)  The last
    sample is the last stamp, the first and last positions the recorded ones bit
    for bit, with linear or cubic interpolation, and their orientations the
    recorded rotations; in between, a constant velocity is reproduced.
    """
    rng = np.random.default_rng(4)
    for duration in (2.0, 2.03, 2.07, 2.079, 0.3, 5.0 + 1e-7):
        times = np.concatenate([[0.0], np.sort(rng.uniform(0.0, duration, 40)), [duration]]) + 1.5
        positions = 0.1 + 0.4 * (times - 1.5)[:, None] * np.array([1.0, -0.5, 0.2])
        quats = random_quats(rng, len(times))
        demo = Demo(times, np.hstack([positions, quats]), {}, 'd')
        for method in ('linear', 'cubic'):
            out = resample(demo, method=method)
            assert out.times[0] == demo.times[0] and out.times[-1] == demo.times[-1]
            assert out.duration == demo.duration
            np.testing.assert_array_equal(out.states[[0, -1], :3], demo.states[[0, -1], :3])
            # the same rotations (the last quaternion possibly negated: q and -q are one rotation)
            np.testing.assert_allclose(
                angle_between(out.states[[0, -1], 3:], demo.states[[0, -1], 3:]), 0.0, atol=1e-7
            )
            np.testing.assert_allclose(out.states[0, 3:], demo.states[0, 3:], atol=1e-15)
            np.testing.assert_allclose(
                out.states[:, :3],
                0.1 + 0.4 * (out.times - 1.5)[:, None] * [1.0, -0.5, 0.2],
                atol=1e-9,
            )
            assert len(out.times) == round(demo.duration / PAPER_DT) + 1


def test_resample_errors_name_the_demo():
    short = Demo(np.linspace(0.0, 0.25, 10), np.zeros((10, 3)), {}, 'blip')
    with pytest.raises(DemoError, match="demo 'blip', field 'times'.*4 samples at dt = 0.08 s"):
        resample(short)
    with pytest.raises(TPProMPError, match='positive number of seconds'):
        resample(short, dt=0.0)


def test_step_range_holds_every_dt_that_gives_the_grid():
    rng = np.random.default_rng(6)
    for duration in rng.uniform(0.4, 6.0, 200):
        demo = Demo(np.linspace(0.0, duration, 50), np.zeros((50, 3)), {}, 'd')
        for dt in (0.05, PAPER_DT, 0.1):
            out = resample(demo, dt)
            steps = len(out.times) - 1
            lo, hi = step_range(out.times[1] - out.times[0], steps)
            assert lo - 1e-12 <= dt <= hi + 1e-12
            # the range is tight: just inside it the grid has these steps, just outside it one more
            # or one fewer
            eps = 1e-9
            assert (
                round(duration / (lo * (1 + eps))) == steps == round(duration / (hi * (1 - eps)))
            )
            assert (
                round(duration / (lo * (1 - eps))) == steps + 1
                and round(duration / (hi * (1 + eps))) == steps - 1
            )


def test_a_grid_of_more_than_max_samples_is_refused_before_it_is_built():
    t = np.linspace(0.0, 4.0, 50)
    demo = Demo(t, np.column_stack([t, t, t]), {'a': RigidTransform()}, 'long')
    assert len(resample(demo, 4.0 / (MAX_SAMPLES - 1)).times) == MAX_SAMPLES
    # 1e-4 s over 4 s: the DTW of 40001-sample demos would need 64 GB
    with pytest.raises(DemoError, match=r"'long', field 'times': lasts 4 s: 40001 samples at "
                                        rf'dt = 0.0001 s, more than MAX_SAMPLES = {MAX_SAMPLES}'):
        resample(demo, 1e-4)
