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
Demonstrations and via-points: the validated inputs of the model.

Units: seconds, metres; orientations as unit quaternions (x, y, z, w).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Callable, Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike

from .errors import CovarianceError, DemoError, FrameError, PhaseError, RangeError, TPProMPError
from .frames import as_unit_quaternion, RigidTransform

#: Shortest demo accepted (after merging repeated stamps): fewer samples cannot pin down a
#: trajectory.
MIN_SAMPLES = 5
#: Seconds a stamp may step back and still count as a repeat of the previous stamp (see
#: :func:`merge_repeated_stamps`).
STAMP_TOLERANCE = 1e-3


def _num(x: float) -> str:
    """Format a float as a plain number for messages (not np.float64(...))."""
    return f'{float(x):.9g}'


def run_stamps(times: np.ndarray, name: str = 'demo',
               tolerance: float = STAMP_TOLERANCE) -> np.ndarray:
    """
    Return the stamp each sample's run started with (n,): times (n,) s, non-empty, checked.

    A stamp more than ``tolerance`` s before the latest one so far is a :class:`DemoError`
    (truly decreasing times), as :func:`merge_repeated_stamps` has it.
    """
    run_stamp = np.maximum.accumulate(times)
    back = run_stamp - times
    if np.any(back > tolerance):
        i = int(np.argmax(back > tolerance))
        raise DemoError(
            name,
            'times',
            f'decreasing at index {i} ({_num(run_stamp[i])} -> {_num(times[i])} s, '
            f'{_num(back[i])} s back; up to {_num(tolerance)} s back counts as a '
            'repeated stamp)',
        )
    return run_stamp


def merge_repeated_stamps(
    times: ArrayLike, states: ArrayLike, name: str = 'demo', tolerance: float = STAMP_TOLERANCE
) -> tuple[np.ndarray, np.ndarray, int]:
    """
    Merge each run of repeated stamps into one sample.

    Returns (times, states, merged); merged is the number of samples removed.

    The one rule for timestamps, applied wherever demos enter (:class:`Demo`,
    and through it the bag reader and the preprocessing's ``RawDemo``).
    A sample whose stamp is at most ``tolerance`` s before or equal to the
    stamp its run started with belongs to that run; a later stamp starts a new
    run; one further back is a :class:`DemoError` (truly decreasing times).
    A run becomes one sample at the run's stamp (its first, which is also its
    latest) holding the mean of the run's states: positions averaged, and
    quaternions (x, y, z, w) put in the hemisphere of the run's first one,
    averaged and normalised.  Finite times and states are required.

    Why merge and not spread the samples over the time to the next stamp:
    equal stamps mean the recorder (a DTW-aligned export, a tracker whose
    clock ticks slower than its frames) put those samples at one instant, so
    the state at that instant is best estimated by their mean; spreading would
    invent timing that is in no message and has no next stamp to spread the
    last run to.  The mean also does not depend on the order of the samples
    within a run, which bag readers do not guarantee for equal stamps.  Forward
    steps are never merged, however small: a 1 kHz recorder's 1 ms steps are
    real samples.
    """
    times = np.asarray(times, dtype=float)
    states = np.asarray(states, dtype=float)
    if len(times) == 0:
        return times, states, 0
    run_stamp = run_stamps(times, name, tolerance)
    starts = np.flatnonzero(np.concatenate([[True], times[1:] > run_stamp[:-1]]))
    if len(starts) == len(times):
        return times, states, 0
    if states.shape[1] == 7:
        run = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, len(times))))
        first = states[starts[run], 3:]
        states = states.copy()
        states[:, 3:] *= np.where(np.einsum('ij,ij->i', states[:, 3:], first) < 0, -1.0, 1.0)[
            :, None
        ]
    merged = (
        np.add.reduceat(states, starts, axis=0) / np.diff(np.append(starts, len(times)))[:, None]
    )
    if states.shape[1] == 7:
        merged[:, 3:] /= np.linalg.norm(merged[:, 3:], axis=1, keepdims=True)
    return times[starts], merged, len(times) - len(starts)


#: Accepted input range.  Positions (object poses, demo states, via-points, obstacles) within
#: MAX_COORDINATE_M of the world origin: far beyond any workspace, and far from where squares and
#: products of coordinates overflow (predictions there are exact to about 1e-9 m).  Via-point and
#: obstacle sizes (std, radius, m) within [MIN_STD_M, MAX_COORDINATE_M].  Demo and model durations
#: in
#: [MIN_DURATION_S, MAX_DURATION_S], demo time stamps within MAX_TIME_S of 0 (Unix times fit).
MAX_COORDINATE_M = 1e6
MIN_STD_M = 1e-9
MIN_DURATION_S, MAX_DURATION_S = 1e-3, 86400.0
MAX_TIME_S = 1e10


def check_range(values: ArrayLike, low: float, high: float, what: str, unit: str) -> None:
    """
    Raise RangeError unless every finite entry of ``values`` lies in [low, high].

    NaN and inf are left to the caller's own check.
    """
    v = np.asarray(values, dtype=float)
    if v.size and low <= v.min() and v.max() <= high:  # all in range (NaN fails both tests)
        return
    bad = np.isfinite(v) & ((v < low) | (v > high))
    if bad.any():
        raise RangeError(
            f'{what}: {v[bad].flat[0]:.6g} {unit} lies outside the accepted range [{low:g},'
            f' {high:g}] {unit}'
        )


def real_number(value: object) -> float | None:
    """
    Return ``value`` as a float if it is a real number (not a bool), else None.

    An int beyond the floats' range (JSON holds any) is +-inf, which a finiteness check refuses.
    """
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        try:
            return float(value)
        except OverflowError:
            return math.inf if value > 0 else -math.inf
    return None


def real_array(values: ArrayLike, refused: str = 'bcmM') -> np.ndarray | None:
    """
    Return ``values`` as a new float array, or None where they are no real numbers.

    Numbers written as text read as numbers; other text, ragged lists and objects are None, and
    so are arrays of the dtype kinds ``refused`` (default bool, complex, timedelta, datetime:
    True is no second, and a complex part would be dropped).
    """
    try:
        a = np.asarray(values)
        return None if a.dtype.kind in refused else a.astype(float)
    except (TypeError, ValueError):
        return None


def is_integer(value: object) -> bool:
    """Tell whether ``value`` is an integer (not a bool)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def unit_quaternions(quaternions: np.ndarray) -> tuple[np.ndarray, str | None]:
    """
    Return quaternion rows (n, 4) normalised, and what is wrong if one is not unit (to 1e-2).

    The problem names the sample and its norm; None: every one is unit.
    """
    with np.errstate(over='ignore'):  # an overflowing norm is a problem like any other
        norms = np.linalg.norm(quaternions, axis=1)
    worst = int(np.argmax(np.abs(norms - 1.0)))
    if not abs(norms[worst] - 1.0) <= 1e-2:
        return quaternions, (f'quaternion at sample {worst} has norm {norms[worst]:.4g}, '
                             'expected 1 (x, y, z, w)')
    return quaternions / norms[:, None], None


def check_position(position: ArrayLike, what: str) -> None:
    """Raise RangeError unless every coordinate (m) of ``position`` is within MAX_COORDINATE_M."""
    check_range(position, -MAX_COORDINATE_M, MAX_COORDINATE_M, what, 'm')


@dataclass(frozen=True)
class Demo:
    """
    One demonstration: the gripper trajectory and the pose of every task frame.

    times:  (T,) seconds, non-decreasing (any origin); repeated stamps are merged by
            :func:`merge_repeated_stamps`, so the demo's own times are strictly increasing.
    states: (T, 3) positions in metres, or (T, 7) position + quaternion (x, y, z, w).
    frames: frame name -> :class:`RigidTransform`, the object poses for this demo.
    name:   used in every error message about this demo.
    merged: samples merged away for repeated stamps: those merged here plus the
            number given (so ``dataclasses.replace`` keeps a demo's count).
    recorded_duration: s the motion lasted as recorded, for a demo put on another's timing
            (:func:`~.preprocess.dtw.align`: every aligned demo lasts the reference's
            duration); None: its own.  The prior of an observed motion's duration reads it
            (``TPProMP.fit``'s ``summary['durations_s']``, eq. O1 of core/observe.py): a live
            motion lasts what the recordings lasted, not the reference.
    """

    times: np.ndarray
    states: np.ndarray
    frames: dict = field(default_factory=dict)
    name: str = 'demo'
    merged: int = 0
    recorded_duration: float | None = None

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float)
        states = np.asarray(self.states, dtype=float)
        if times.ndim != 1:
            raise DemoError(self.name, 'times', f'expected shape (T,), got {times.shape}')
        if states.ndim != 2 or states.shape[1] not in (3, 7):
            raise DemoError(
                self.name,
                'states',
                'expected shape (T, 3) positions or (T, 7) position + quaternion, got'
                f' {states.shape}',
            )
        if states.shape[0] != times.shape[0]:
            raise DemoError(
                self.name, 'states', f'{states.shape[0]} samples but {times.shape[0]} times'
            )
        if not np.all(np.isfinite(times)):
            raise DemoError(
                self.name, 'times', f'not finite at index {int(np.argmin(np.isfinite(times)))}'
            )
        bad = ~np.all(np.isfinite(states), axis=1)
        if bad.any():
            raise DemoError(self.name, 'states', f'NaN or inf at sample {int(np.argmax(bad))}')
        if not len(times):
            raise DemoError(self.name, 'times', f'0 samples, need at least {MIN_SAMPLES}')
        self._in_range(check_range, times, -MAX_TIME_S, MAX_TIME_S, 'times', 's')
        self._in_range(check_position, states[:, :3], 'states')
        if self.recorded_duration is not None:
            if not np.isfinite(self.recorded_duration):
                raise DemoError(self.name, 'recorded_duration',
                                f'not finite: {self.recorded_duration}')
            self._in_range(check_range, self.recorded_duration, MIN_DURATION_S, MAX_DURATION_S,
                           'recorded_duration', 's')
        if states.shape[1] == 7:
            quaternions, problem = unit_quaternions(states[:, 3:])
            if problem:
                raise DemoError(self.name, 'states', problem)
            states = np.hstack([states[:, :3], quaternions])
        # merging first: stamps that go back are named as such, not as a negative duration
        times, states, merged = merge_repeated_stamps(times, states, self.name)
        self._in_range(
            check_range, times[-1] - times[0], MIN_DURATION_S, MAX_DURATION_S, 'duration', 's'
        )
        if times.shape[0] < MIN_SAMPLES:
            after = f' after merging {merged} repeated stamp(s)' if merged else ''
            raise DemoError(
                self.name, 'times', f'{times.shape[0]} samples{after}, need at least {MIN_SAMPLES}'
            )
        if not isinstance(self.frames, dict):
            raise DemoError(self.name, 'frames', 'expected a dict frame name -> RigidTransform')
        for fname, pose in self.frames.items():
            if not isinstance(pose, RigidTransform):
                raise DemoError(
                    self.name,
                    f'frames[{fname!r}]',
                    f'expected RigidTransform, got {type(pose).__name__}',
                )
            self._in_range(check_position, pose.b, f'frames[{fname!r}]')
        times.setflags(write=False)
        states.setflags(write=False)
        object.__setattr__(self, 'times', times)
        object.__setattr__(self, 'states', states)
        object.__setattr__(self, 'merged', int(self.merged) + merged)

    def _in_range(self, check: Callable[..., None], *args: Any) -> None:
        """
        Run ``check(*args)``; its RangeError is re-raised as a DemoError naming this demo.

        The DemoError also names the field.
        """
        try:
            check(*args)
        except RangeError as e:
            field, _, problem = str(e).partition(': ')
            raise DemoError(self.name, field, problem) from None

    @property
    def phase(self) -> np.ndarray:
        """Normalised phase z in [0, 1] from this demo's own timestamps."""
        return phase_from_times(self.times)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    @property
    def as_recorded_duration(self) -> float:
        """Return ``recorded_duration``, or for a demo on its own timing its duration (s)."""
        return self.duration if self.recorded_duration is None else float(self.recorded_duration)

    @property
    def dim(self) -> int:
        return self.states.shape[1]


def phase_from_times(times: ArrayLike) -> np.ndarray:
    """z_t = (t - t_0) / (t_T - t_0): the ProMP phase of each sample."""
    times = np.asarray(times, dtype=float)
    return (times - times[0]) / (times[-1] - times[0])


def interp_columns(x_new: ArrayLike, x: ArrayLike, values: ArrayLike) -> np.ndarray:
    """
    Piecewise-linear interpolation of every column of ``values`` (``np.interp`` per column).

    Parameters
    ----------
    x_new : array, shape (K,)
        Where to evaluate, e.g. phases or times.
    x : array, shape (T,)
        Increasing sample positions.
    values : array, shape (T, D)
        Samples, one column per state dimension.

    Returns
    -------
    array, shape (K, D)
        The interpolated columns; outside ``[x[0], x[-1]]`` the end values.

    """
    x_new, x = np.asarray(x_new, dtype=float), np.asarray(x, dtype=float)
    values = np.asarray(values, dtype=float)
    return np.column_stack([np.interp(x_new, x, values[:, k]) for k in range(values.shape[1])])


def states_at(demo: Demo, phases: ArrayLike) -> np.ndarray:
    """
    Return a demo's states (len(phases), D) at the given phases.

    Linearly interpolated over the demo's own phase.

    Positions in metres; for 7-D states the interpolated quaternions (x, y, z, w)
    are renormalised.
    """
    z = check_phases(phases)
    out = interp_columns(z, demo.phase, demo.states)
    if demo.dim == 7:
        out[:, 3:] /= np.linalg.norm(out[:, 3:], axis=1, keepdims=True)
    return out


def check_phases(phases: ArrayLike, what: str = 'phases') -> np.ndarray:
    """Phases as a 1-D float array, each finite and in [0, 1]."""
    z = real_array(phases, 'bc')  # True is no phase 1, and a complex one would lose its part
    if z is None:
        raise PhaseError(f'{what}: expected real numbers in [0, 1], got {phases!r:.100}')
    z = np.atleast_1d(z)
    if z.ndim != 1:
        raise PhaseError(f'{what}: expected a 1-D array of phases, got shape {z.shape}')
    if z.size and not (0.0 <= z.min() and z.max() <= 1.0):  # NaN fails both comparisons
        if not np.all(np.isfinite(z)):
            raise PhaseError(f'{what}: not finite')
        raise PhaseError(f'{what}: must lie in [0, 1], got range [{z.min():.6g}, {z.max():.6g}]')
    return z


def check_frame_poses(
    frame_poses: Mapping[str, RigidTransform], names: Iterable[str], what: str = 'frame_poses'
) -> list[RigidTransform]:
    """Return the poses for exactly the model's frames, in the model's frame order."""
    if not isinstance(frame_poses, dict):
        raise FrameError(f'{what}: expected a dict frame name -> RigidTransform')
    missing = [n for n in names if n not in frame_poses]
    if missing:
        raise FrameError(f'{what}: missing frame(s) {missing}; the model has frames {list(names)}')
    poses = [frame_poses[n] for n in names]
    for n, p in zip(names, poses):
        if not isinstance(p, RigidTransform):
            raise FrameError(f'{what}[{n!r}]: expected RigidTransform, got {type(p).__name__}')
    # all positions at once (a pose's b is finite); the per-pose check names the one out of range
    if poses and np.abs([p.b for p in poses]).max() > MAX_COORDINATE_M:
        for n, p in zip(names, poses):
            check_position(p.b, f'{what}[{n!r}] position')
    return poses


@dataclass(frozen=True)
class ViaPoint:
    """
    A desired world-frame state at a phase, with its uncertainty.

    phase:    z in [0, 1].
    position: (3,) metres in the world (the frame the object poses are given in).
    cov:      (3, 3) covariance in m^2, or give ``std`` (metres, scalar) instead.
    orientation / orientation_cov: optional unit quaternion (x, y, z, w) and its
      4x4 covariance (or ``orientation_std``) for 7-D models; omitted, the
      orientation is left free.
    """

    phase: float
    position: np.ndarray
    cov: np.ndarray | None = None
    std: float | None = None
    orientation: np.ndarray | None = None
    orientation_cov: np.ndarray | None = None
    orientation_std: float | None = None

    def __post_init__(self) -> None:
        """
        Check ranges only.

        Shapes, finiteness and definiteness are checked where the model uses the via-point.
        """
        for what, value in (
            ('position', self.position),
            ('std', self.std),
            ('orientation_std', self.orientation_std),
        ):
            if value is not None and np.asarray(value).dtype.kind in 'iuf':
                if what == 'position':
                    check_position(value, 'via-point position')
                else:
                    check_range(value, MIN_STD_M, MAX_COORDINATE_M, f'via-point {what}', 'm')
        for what, value in (('cov', self.cov), ('orientation_cov', self.orientation_cov)):
            if value is not None and np.asarray(value).dtype.kind in 'iuf':
                check_range(
                    value, -(MAX_COORDINATE_M**2), MAX_COORDINATE_M**2, f'via-point {what}', 'm^2'
                )


def check_demos(demos: Iterable[Demo]) -> tuple[list[Demo], tuple[str, ...]]:
    """Validate demos; return them as a list and the object names they share (in order)."""
    demos = list(demos)
    if len(demos) < 2:
        raise TPProMPError(f'need at least 2 demonstrations, got {len(demos)}')
    for i, d in enumerate(demos):
        if not isinstance(d, Demo):
            raise DemoError(f'#{i}', 'demo', f'expected a Demo, got {type(d).__name__}')
    first = demos[0]
    names = tuple(first.frames)
    if not names:
        raise FrameError(f'demo {first.name!r}: has no task frames')
    for d in demos[1:]:
        if set(d.frames) != set(names):
            raise FrameError(
                f"demo {d.name!r}: frames {sorted(d.frames)} differ from demo {first.name!r}'s "
                f'{sorted(names)}'
            )
        if d.dim != first.dim:
            raise DemoError(
                d.name,
                'states',
                f"dimension {d.dim} differs from demo {first.name!r}'s {first.dim}",
            )
    return demos, names


def via_point_state(
    vp: ViaPoint, D: int, what: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return a via-point's checked world state (D,), covariance (D, D) and observed mask (D,).

    D: the model's state dimension, 3 or 7; what: the via-point's name in errors.
    """
    if not ((phase := real_number(vp.phase)) is not None and 0.0 <= phase <= 1.0):
        check_phases([vp.phase], f'{what} phase')  # anything but a plain number in [0, 1]
    position = _finite_vector(vp.position, 3, f'{what} position')
    position_cov = _via_covariance(vp.cov, vp.std, 3, f'{what} position')
    if D == 3 and vp.orientation is None:
        return position, position_cov, np.ones(3, bool)
    state, cov, mask = np.zeros(D), np.eye(D), np.zeros(D, bool)
    state[:3], cov[:3, :3], mask[:3] = position, position_cov, True
    if vp.orientation is not None:
        if D != 7:
            raise TPProMPError(
                f'{what}: has an orientation but the model is position-only ({D}-D)'
            )
        q = _finite_vector(vp.orientation, 4, f'{what} orientation')
        state[3:] = as_unit_quaternion(q, f'{what} orientation')
        cov[3:, 3:] = _via_covariance(
            vp.orientation_cov, vp.orientation_std, 4, f'{what} orientation'
        )
        mask[3:] = True
    return state, cov, mask


def _finite_vector(v: ArrayLike, n: int, what: str) -> np.ndarray:
    try:
        out = np.asarray(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):  # text, None, mixed sequences
        raise TPProMPError(f'{what}: expected {n} finite numbers, got {v!r}') from None
    if out.shape != (n,) or not np.isfinite(out).all():
        raise TPProMPError(f'{what}: expected {n} finite numbers, got {out.tolist()}')
    return out


def _via_covariance(
    cov: ArrayLike | None, std: float | None, n: int, what: str
) -> np.ndarray:
    if (cov is None) == (std is None):
        raise CovarianceError(f'{what}: give exactly one of a covariance or a scalar std')
    if std is not None:
        if real_number(std) is None:
            raise CovarianceError(f'{what}: std must be one number (m), got {std!r}; give a '
                                  'covariance for one per axis')
        std = float(std)
        if not (math.isfinite(std) and std > 0):
            raise CovarianceError(f'{what}: std must be a positive number, got {std}')
        return std**2 * np.eye(n)
    cov = np.asarray(cov, dtype=float)
    if cov.shape != (n, n) or not np.all(np.isfinite(cov)):
        raise CovarianceError(
            f'{what}: covariance must be a finite {n}x{n} matrix, got shape {cov.shape}'
        )
    if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-15):
        raise CovarianceError(f'{what}: covariance is not symmetric')
    if np.linalg.eigvalsh(cov).min() <= 0:
        raise CovarianceError(f'{what}: covariance is singular or not positive definite')
    return cov
