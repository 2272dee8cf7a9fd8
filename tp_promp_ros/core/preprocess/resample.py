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
Resampling to a common time step (TP-ProMP sec. II-B; the paper uses 0.08 s).

Positions are interpolated linearly or by a cubic spline, orientations by
slerp (spherical linear interpolation) between neighbouring samples.
Units: times in seconds, positions in metres, quaternions (x, y, z, w).
"""

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

from ..demos import Demo, interp_columns, MIN_SAMPLES
from ..errors import DemoError, TPProMPError
from ..frames import continuous_quaternions

#: Most samples a resampled demo may have: the DTW alignment of two such demos takes 40 bytes
#: per sample pair (2000 x 2000: 0.75 s, 200 MB; 4000 x 4000: 2.5 s, 850 MB), and the
#: reference choice aligns every pair of demos.  160 s at the paper's 0.08 s.
MAX_SAMPLES = 2000

#: The paper's common time step (s).
PAPER_DT = 0.08
METHODS = ('linear', 'cubic')
#: Below this angle between two quaternions slerp falls back to a normalised lerp (no 0/0).
_SLERP_LINEAR_BELOW = 1e-8


def slerp(q0: ArrayLike, q1: ArrayLike, u: ArrayLike) -> np.ndarray:
    """
    Spherical linear interpolation from q0 (u = 0) to q1 (u = 1) along the shorter arc.

    q0, q1: (..., 4) unit quaternions (x, y, z, w); u: (...) in [0, 1].  All
    broadcast together.  Returns unit quaternions (..., 4); at u = 0 the result
    is q0 itself, at u = 1 it is q1 or -q1 (the same rotation, on q0's hemisphere).
    """
    q0 = np.asarray(q0, dtype=float)
    q1 = np.asarray(q1, dtype=float)
    u = np.asarray(u, dtype=float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.clip(np.abs(dot), 0.0, 1.0)
    theta = np.arccos(dot)
    sin_theta = np.sin(theta)
    small = theta < _SLERP_LINEAR_BELOW
    safe = np.where(small, 1.0, sin_theta)
    w0 = np.where(small, 1.0 - u, np.sin((1.0 - u) * theta) / safe)
    w1 = np.where(small, u, np.sin(u * theta) / safe)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def interpolate_states(
    times: ArrayLike, states: ArrayLike, new_times: ArrayLike, method: str = 'linear'
) -> np.ndarray:
    """
    States (T, 3) or (T, 7) given at ``times`` (T,) s, evaluated at ``new_times`` (K,) s.

    Positions (m): 'linear' or 'cubic' (not-a-knot cubic spline).  Quaternions
    (x, y, z, w), for 7-D states: slerp between the two neighbouring samples,
    after making the samples sign-continuous; results are unit quaternions.
    ``new_times`` must lie within [times[0], times[-1]].

    Parameters
    ----------
    times : array, shape (T,)
        Sample times, seconds, increasing.
    states : array, shape (T, D)
        States, D = 3 (position, m) or 7 (position, quaternion x, y, z, w).
    new_times : array, shape (K,)
        Times to evaluate at, seconds.
    method : str
        'linear' or 'cubic', for the positions.

    Returns
    -------
    states : array, shape (K, D)
        The states at ``new_times``.

    """
    if method not in METHODS:
        raise TPProMPError(f'interpolation method must be one of {METHODS}, got {method!r}')
    times = np.asarray(times, dtype=float)
    states = np.asarray(states, dtype=float)
    new_times = np.asarray(new_times, dtype=float)
    if new_times.size and (new_times.min() < times[0] or new_times.max() > times[-1]):
        raise TPProMPError(
            f'interpolation times [{new_times.min():.6g}, {new_times.max():.6g}] s leave the '
            f'sampled span [{times[0]:.6g}, {times[-1]:.6g}] s'
        )
    if method == 'cubic':
        positions = CubicSpline(times, states[:, :3], axis=0)(new_times)
    else:
        positions = interp_columns(new_times, times, states[:, :3])
    if states.shape[1] == 3:
        return positions
    quats = continuous_quaternions(states[:, 3:])
    k = np.clip(np.searchsorted(times, new_times, side='right') - 1, 0, len(times) - 2)
    u = np.clip((new_times - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)
    return np.hstack([positions, slerp(quats[k], quats[k + 1], u)])


def resample(demo: Demo, dt: float = PAPER_DT, method: str = 'linear') -> Demo:
    """
    Return the demo sampled at equal steps of about ``dt`` seconds over its whole span.

    Frames and name kept.

    The grid has m = round(duration / dt) (at least 1) equal steps of
    duration / m from the first stamp to exactly the last, so no part of the
    demo is dropped and the step is within dt / (2 m) of ``dt`` (2 % for a
    2 s demo at the paper's 0.08 s); a grid keeping ``dt`` would need a
    shorter last step, and the DTW and the time normalization count steps.
    The first and last states are the recorded ones: positions exactly, the
    orientation the same rotation to rounding (slerp at the end samples; the
    last quaternion possibly negated).  See :func:`step_range` for the steps
    ``dt`` a grid is consistent with.  A grid of fewer than MIN_SAMPLES or
    more than :data:`MAX_SAMPLES` samples is a DemoError.
    """
    dt = float(dt)
    if not (np.isfinite(dt) and dt > 0):
        raise TPProMPError(f'resampling step dt must be a positive number of seconds, got {dt}')
    steps = max(1, int(np.round(demo.duration / dt)))
    if not MIN_SAMPLES <= steps + 1 <= MAX_SAMPLES:
        raise DemoError(
            demo.name,
            'times',
            f'lasts {demo.duration:.3g} s: {steps + 1} samples at dt = {dt:g} s, '
            + (f'need at least {MIN_SAMPLES}' if steps + 1 < MIN_SAMPLES else
               f'more than MAX_SAMPLES = {MAX_SAMPLES} (a larger dt, or shorter demos)'),
        )
    new_times = demo.times[0] + (demo.duration / steps) * np.arange(steps + 1)
    new_times[-1] = demo.times[-1]
    states = interpolate_states(demo.times, demo.states, new_times, method)
    states[[0, -1], :3] = demo.states[
        [0, -1], :3
    ]  # a spline at its end knots can be off in the last bits
    return Demo(new_times, states, demo.frames, demo.name)


def step_range(step: float, n_steps: int) -> tuple[float, float]:
    """
    Return (lo, hi), the range of dt (s) for which :func:`resample` keeps the grid.

    That is, it gives ``n_steps`` equal steps of ``step`` s.

    round(n_steps step / dt) = n_steps holds for
    n_steps step / (n_steps + 1/2) <= dt <= n_steps step / (n_steps - 1/2).
    """
    return n_steps * step / (n_steps + 0.5), n_steps * step / (n_steps - 0.5)
