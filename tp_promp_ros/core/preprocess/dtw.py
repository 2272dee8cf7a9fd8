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
Dynamic time warping onto a reference demo (TP-ProMP sec. II-C), and plain time normalization.

The reference is the demo with the median duration (on ties, the one the
others warp onto at the least cost, see :func:`median_reference`); the cost is the
difference in gripper speed.  A warp j(i) maps reference sample i to a
(fractional) sample of the demo; the realigned demo x(j(i)) then moves, on
the reference's clock, at speed j'(i) v(j(i)), and the cost of the warp is
the mean over reference samples of |v_ref(i) - j'(i) v(j(i))| (m/s): the
speed difference of the realigned demo, which a planted time warp drives
to zero (comparing the raw speeds v_ref(i) and v(j) instead would pull the
path towards equal speeds rather than equal progress).

Slope constraint (Myers, Rabiner & Rosenberg 1980): the path moves by
(di, dj) in {(1, 1), (1, 2), (2, 1), (2, 3), (3, 2)} reference/demo samples,
linear in between, so every local slope dj/di lies between 1/2 and 2 (the
demo's step is between half and twice the reference's).  With the cost of
a move summed over its di reference samples, the recursion

    D[i, j] = min over moves of  D[i-di, j-dj] + sum_{k<di} |v_ref[i-k] - (dj/di) v(j - k dj/di)|,
    D[0, 0] = 0,

gives the optimal warp, and D[N-1, M-1] / (N-1) its cost.  Row i depends on
rows i-1..i-3 only: the loop runs over rows, each row a few vector operations.

Aligned demos take the reference's timing: sample i of an aligned demo is
the demo at its fractional sample j(i), positions interpolated linearly (or
by cubic spline), quaternions by slerp.

Units: times in seconds, positions in metres, speeds and costs in m/s, quaternions (x, y, z, w).
"""

from dataclasses import dataclass
import math
from typing import Any, Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .resample import interpolate_states, step_range
from .segmentation import gripper_speed
from ..demos import Demo
from ..errors import DemoError, TPProMPError

#: DTW moves (reference samples, demo samples); every slope dj/di lies in [SLOPE_MIN, SLOPE_MAX].
MOVES = ((1, 1), (1, 2), (2, 1), (2, 3), (3, 2))
SLOPE_MIN, SLOPE_MAX = 0.5, 2.0
METHODS = ('dtw', 'normalize')
#: Samples of two demos count as equally spaced when their steps differ by less than this (s).
STEP_TOL = 1e-6


@dataclass(frozen=True)
class Warp:
    """
    A monotone map from reference samples to (fractional) demo samples.

    index: (N,) demo sample index matched to each reference sample, from 0 to M - 1.
    path:  (P, 2) integer (reference, demo) sample pairs the warp passes through
           (linear in between).
    cost:  mean over reference samples 1..N-1 of the realigned speed difference
           |v_ref(i) - j'(i) v(j(i))|, m/s (see :func:`warp_cost`).
    """

    index: np.ndarray
    path: np.ndarray
    cost: float


def _speed(v: ArrayLike, what: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.ndim != 1 or len(v) < 2 or not np.all(np.isfinite(v)):
        raise TPProMPError(
            f'dtw: {what} must be a finite (T,) speed profile with T >= 2, got shape {v.shape}'
        )
    return v


def warp_cost(reference: ArrayLike, speed: ArrayLike, index: ArrayLike) -> float:
    """
    Return the mean of |v_ref(i) - j'(i) v(j(i))| (m/s) over reference samples 1..N-1.

    ``index`` (N,) is the warp.

    reference (N,) and speed (M,): gripper speeds in m/s at the same time
    step; j'(i) = index[i] - index[i-1]; v(j) is linearly interpolated.
    """
    reference, speed = _speed(reference, 'reference'), _speed(speed, 'speed')
    index = np.asarray(index, dtype=float)
    matched = np.diff(index) * np.interp(index[1:], np.arange(len(speed)), speed)
    return float(np.abs(reference[1:] - matched).mean())


def dtw(reference: ArrayLike, speed: ArrayLike) -> Warp:
    """
    Slope-constrained DTW of a speed profile ``speed`` (M,) onto ``reference`` (N,), both m/s.

    Same time step.

    Returns the optimal :class:`Warp` (moves :data:`MOVES`, cost D[N-1, M-1] / (N-1)).
    Raises TPProMPError when no such path joins the two ends, i.e. unless
    (N-1)/2 <= M-1 <= 2 (N-1).
    """
    ref, v = _speed(reference, 'reference'), _speed(speed, 'speed')
    n, m = len(ref), len(v)
    if not joinable(n, m):
        raise TPProMPError(
            f'dtw: cannot align {m} samples onto {n}: slopes between {SLOPE_MIN:g} and '
            f'{SLOPE_MAX:g} join only lengths within a factor 2'
        )
    j = np.arange(m)
    steps = np.array(MOVES)
    # cost[i, c, j]: cost of move c ending at (i, j); inf where the move would start before row 0
    cost = np.zeros((n, len(MOVES), m))
    for c, (di, dj) in enumerate(MOVES):
        r = dj / di
        cost[:di, c] = np.inf
        for k in range(di):
            cost[di:, c] += np.abs(
                ref[di - k:n - k, None] - r * np.interp(j - k * r, j, v)[None, :]
            )
    pad = int(steps[:, 1].max())
    width = m + pad
    acc = np.full(n * width, np.inf)  # D[i, j] = acc[i * width + pad + j], row-major
    acc[pad] = 0.0
    # flat offset of each move's start cell relative to row i's cell (i, j); rows before 0 wrap
    # around harmlessly, since their move cost is inf
    start = pad - steps[:, 1, None] + j[None, :] - steps[:, 0, None] * width
    choice = np.zeros((n, m), dtype=np.intp)
    for i in range(1, n):
        cand = acc.take(start + i * width)
        cand += cost[i]
        choice[i] = cand.argmin(axis=0)
        acc[i * width + pad:(i + 1) * width] = cand.min(axis=0)
    path: Any = [(n - 1, m - 1)]  # the pairs, then their (P, 2) array
    i, jj = n - 1, m - 1
    while i > 0:
        di, dj = MOVES[choice[i, jj]]
        i, jj = i - di, jj - dj
        path.append((i, jj))
    path = np.array(path[::-1])
    index = np.interp(np.arange(n), path[:, 0], path[:, 1])
    return Warp(index, path, float(acc[n * width - 1] / (n - 1)))


def joinable(n: int, m: int, method: str = 'dtw') -> bool:
    """
    Whether ``method`` aligns a demo of ``m`` samples onto a reference of ``n`` samples.

    'normalize' always does; 'dtw' when (n-1)/2 <= m-1 <= 2 (n-1): the slopes of :data:`MOVES`
    join only lengths within a factor :data:`SLOPE_MAX`.
    """
    return method != 'dtw' or (n - 1 <= SLOPE_MAX * (m - 1) and m - 1 <= SLOPE_MAX * (n - 1))


def time_normalization(reference: ArrayLike, speed: ArrayLike) -> Warp:
    """
    Return the linear warp (no warping).

    Reference sample i -> demo sample i (M-1)/(N-1); same inputs as :func:`dtw`.
    """
    n, m = len(_speed(reference, 'reference')), len(_speed(speed, 'speed'))
    index = np.arange(n) * (m - 1) / (n - 1)
    return Warp(index, np.array([[0, 0], [n - 1, m - 1]]), warp_cost(reference, speed, index))


def median_reference(demos: Sequence[Demo], method: str = 'dtw') -> int:
    """
    Index of the reference demo: of median duration, the one the others warp onto best.

    Candidates are the demos whose duration is closest to the median (within ``STEP_TOL`` s):
    with an even number of demos the two middle ones always are, and exported recordings often
    share one duration.  Of these, the one ``method`` joins the most other demos to (DTW only
    lengths within a factor 2, see :func:`joinable`) is taken, then the one with the least
    summed warp cost of those demos' gripper speed onto it (m/s): the medoid under the
    alignment's own cost; then the first name.  The choice depends on the demos' content, not
    their order: the learner reading bags sorted by name and the core given the same demos in
    another order align them onto the same reference.
    """
    durations = np.array([d.duration for d in demos])
    off = np.abs(durations - np.median(durations))
    candidates = np.flatnonzero(off <= off.min() + STEP_TOL)
    if len(candidates) == 1:
        return int(candidates[0])
    warp = dtw if method == 'dtw' else time_normalization
    speeds = [gripper_speed(d.times, d.states[:, :3]) for d in demos]

    def rank(i: int) -> tuple[int, float, str]:
        others = [v for j, v in enumerate(speeds) if j != i]
        joined = [v for v in others if joinable(len(speeds[i]), len(v), method)]
        # fsum: the same total in any order of the demos
        cost = math.fsum(warp(speeds[i], v).cost for v in joined)
        return len(others) - len(joined), cost, demos[i].name

    return min((int(i) for i in candidates), key=rank)


@dataclass(frozen=True)
class Alignment:
    """
    Demos on the reference's timing.

    demos:     aligned demos (input order), times = the reference's, from 0 s.
    reference: index of the reference demo.
    warps:     the :class:`Warp` of each demo onto the reference (identity for the reference).
    method:    'dtw' or 'normalize'.
    """

    demos: list[Demo]
    reference: int
    warps: list[Warp]
    method: str


def _uniform_step(demo: Demo) -> float:
    steps = np.diff(demo.times)
    if steps.max() - steps.min() > STEP_TOL:
        raise DemoError(
            demo.name,
            'times',
            f'steps vary from {steps.min():.6g} to {steps.max():.6g} s; '
            'DTW needs a common time step: resample first',
        )
    return float(steps.mean())


def _steepest(n: int, m: int) -> float:
    """Return the steepest slope (>= 1, either way) a warp of ``m`` samples onto ``n`` needs."""
    return max(n - 1, m - 1) / min(n - 1, m - 1)


def _check_dtw(demos: Sequence[Demo], ref: Demo) -> None:
    """
    Raise DemoError unless DTW can align every demo onto ``ref``.

    One common time step, each span rounded to whole steps (``step_range``); lengths within the
    slopes' factor 2 of the reference's (:func:`joinable`).  Of several demos too short or too
    long, the one needing the steepest slope is named (then the first name), not the first in
    input order: the pipeline removes the demo named and aligns the rest again, and which
    demos it keeps must not depend on their order.
    """
    step = _uniform_step(ref)
    lo, hi = step_range(step, len(ref.times) - 1)
    for d in demos:
        other = _uniform_step(d)
        other_lo, other_hi = step_range(other, len(d.times) - 1)
        if other_lo > hi + STEP_TOL or lo > other_hi + STEP_TOL:
            raise DemoError(
                d.name,
                'times',
                f"time step {other:.6g} s is not the reference {ref.name!r}'s "
                f'{step:.6g} s, even with each span rounded to whole steps of a '
                'common one: resample first',
            )
    n = len(ref.times)
    apart = [d for d in demos if not joinable(n, len(d.times))]
    if apart:
        d = min(apart, key=lambda d: (-_steepest(n, len(d.times)), d.name))
        raise DemoError(
            d.name,
            'times',
            f'{len(d.times)} samples ({d.duration:.3g} s) cannot be aligned '
            f'onto the reference {ref.name!r} ({n} samples, '
            f'{ref.duration:.3g} s): DTW slopes are limited to '
            f'{SLOPE_MIN:g}..{SLOPE_MAX:g}',
        )


def align(
    demos: Iterable[Demo],
    method: str = 'dtw',
    reference: int | None = None,
    interpolation: str = 'linear',
) -> Alignment:
    """
    Demos (list of :class:`Demo`) realigned to the timing of a reference demo.

    method:    'dtw' (slope-constrained DTW on gripper speed; every demo must be
               sampled at equal steps of one common time step, each span rounded
               to whole steps as ``resample`` does, see ``step_range``) or
               'normalize' (linear time normalization onto the reference's samples).
    reference: index of the reference demo; default the median-duration one.
    Each aligned demo has the reference's times (shifted to start at 0 s) and
    keeps its own frames and name.  A demo DTW cannot align (steps of the
    slope constraint cannot bridge its length) raises DemoError naming it; of
    several, the one needing the steepest slope, then the first name.
    """
    demos = list(demos)
    if method not in METHODS:
        raise TPProMPError(f'alignment method must be one of {METHODS}, got {method!r}')
    if not demos:
        raise TPProMPError('align: no demos')
    ref_index = median_reference(demos, method) if reference is None else int(reference)
    if not 0 <= ref_index < len(demos):
        raise TPProMPError(
            f'align: reference index {ref_index} is not one of the {len(demos)} demos'
        )
    ref = demos[ref_index]
    speeds = [gripper_speed(d.times, d.states[:, :3]) for d in demos]
    if method == 'dtw':
        _check_dtw(demos, ref)
    times = ref.times - ref.times[0]
    aligned: list[Demo] = []
    warps: list[Warp] = []
    for k, (d, v) in enumerate(zip(demos, speeds)):
        if k == ref_index:
            warp = time_normalization(v, v)
        elif method == 'dtw':
            warp = dtw(speeds[ref_index], v)
        else:
            warp = time_normalization(speeds[ref_index], v)
        query_times = np.interp(warp.index, np.arange(len(d.times)), d.times)
        aligned.append(
            Demo(
                times,
                interpolate_states(d.times, d.states, query_times, interpolation),
                d.frames,
                d.name,
                recorded_duration=d.as_recorded_duration,
            )
        )
        warps.append(warp)
    return Alignment(aligned, ref_index, warps, method)
