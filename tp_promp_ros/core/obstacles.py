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
Obstacle-aware prediction.

Negative conditioning away from spheres, and the avoidance mode chosen by them.

Obstacles are spheres in the world frame (the frame the object poses are
given in): centre c (m), radius r (m), optional constant velocity v (m/s),
so the centre at phase z is c + v * z * duration (seconds from the start of
the predicted trajectory).

Collision probability.  At a phase with predicted position N(mu, Sigma)
(the fused TP-ProMP prediction), let u be the unit vector from c to mu and
d = |mu - c|.  The sphere lies inside the slab |u^T (x - c)| <= r, so

    P(enter) <= P_slab = Phi((r - d) / s) - Phi((-r - d) / s),   s = sqrt(u^T Sigma u),

an analytic, deterministic upper bound (no sampling noise, vectorized over
phases and obstacles, tight when the obstacle is small against the spread
along u).  The reported collision probability of an obstacle is its largest
P_slab over the checked phases (per phase, not a union over the whole
trajectory: neighbouring phases are almost perfectly correlated).

Negative conditioning (Alzugaray et al.'s idea, made a constrained
projection).  A phase z is clear of an obstacle when

    d(z) >= r + max(margin, k_p s(z)),   k_p = Phi^-1(1 - level),

which gives P_slab <= level and a mean clearance >= margin.  While some
phase is not clear, the worst phase of each offending obstacle gets a
repulsive pseudo-observation: the hand passes at c + u (r + max(margin, k_p s))
at that phase, constrained along u only (std ``obs_std_fraction`` * s along
u; 1 m, i.e. free, across it), so it is pushed straight out of the inflated
sphere and may move freely sideways.  The pseudo-observations are applied
together with :meth:`TPProMP.condition` (eq. 10-11) to the original mode,
and the check is repeated; a phase that stays short by more than
CLEARANCE_TOL (0.1 mm) gets its target pushed out by the remaining
shortfall.  Conditioning a Gaussian on a linear observation is the
linear-Gaussian MAP step: its mean shift is the one of least Mahalanobis
length in weight space that meets the observation, so the
updated distribution stays as close as possible to the learned one.  Why
this and not a general optimiser: it reuses the model's own, validated
conditioning (frames, 7-D states, quaternion hemispheres), it needs a
handful of small solves (about 8 ms for 5 obstacles near a 2-mode model,
bench/bench_obstacles.py), an obstacle that no phase comes near changes nothing at all (the model
is returned as it is),
and the cost of the move is measured in the learned variability itself:

    sigma = sqrt(dw^T Sigma_w^-1 dw),   dw = mean shift of the stacked weights.

If sigma exceeds ``max_sigma`` (or the loop does not clear every phase in
``max_iter`` rounds) the mode is infeasible: the demos' variability does not
reach a collision-free path, and that is reported, never silently returned.

Mode choice (Stulp et al.: the avoidance strategy depends on where the
obstacle is).  Every mixture component is avoided on its own; infeasible
ones drop out and the rest are ranked by

    score_c = log pi_c - sigma_c^2 / 2,

the prior weight times the Gaussian cost of the move the mode needs (0 for a
mode that is clear already).  The returned model holds the avoided modes
with weights proportional to exp(score), the chosen one first.  Via-points
conditioned into the model before avoidance stay approximately satisfied
(the push is along obstacle directions only); they are not re-imposed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg.lapack import dtrtrs
from scipy.special import ndtr, ndtri

from .demos import (check_position, check_range, is_integer, MAX_COORDINATE_M, MIN_STD_M,
                    ViaPoint)
from .errors import RangeError, TPProMPError
from .frames import RigidTransform
from .promp import ProMP
from .tppromp import TPProMP

#: Variance (m^2) of a repulsive pseudo-observation across its push direction: effectively
#: unconstrained.
FREE_VAR = 1.0
#: Smallest std (m) of a pseudo-observation along its push direction.
MIN_OBS_STD = 1e-4
#: A phase counts as clear when it is short of its required distance by at most this much (m).
CLEARANCE_TOL = 1e-4


class ObstacleError(TPProMPError):
    """An obstacle description is unusable (not finite, non-positive radius, wrong shape)."""


class InfeasibleObstacleError(TPProMPError):
    """
    No mode of the model can avoid the obstacles within the learned variability.

    ``result`` is the :class:`ObstacleResult` with every mode's report (all infeasible).
    """

    def __init__(self, message: str, result: ObstacleResult) -> None:
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class Obstacle:
    """
    A sphere: centre (3,) m and radius m in the world frame.

    Velocity (3,) m/s moves the centre.
    """

    centre: np.ndarray
    radius: float
    velocity: np.ndarray | None = None
    name: str = 'obstacle'

    def __post_init__(self) -> None:
        what = f'obstacle {self.name!r}'
        try:
            centre = np.asarray(self.centre, dtype=float).reshape(-1)
            velocity = (
                np.zeros(3)
                if self.velocity is None
                else np.asarray(self.velocity, dtype=float).reshape(-1)
            )
            radius = float(self.radius)
        except (TypeError, ValueError):  # text, None, nested sequences
            raise ObstacleError(f'{what}: centre and velocity must be 3 numbers (m, m/s) and the '
                                f'radius one (m), got {self.centre!r}, {self.velocity!r}, '
                                f'{self.radius!r}') from None
        for field_name, v in (('centre', centre), ('velocity', velocity)):
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ObstacleError(
                    f'{what}: {field_name} must be 3 finite numbers, got {v.tolist()}'
                )
        if not (np.isfinite(radius) and radius > 0):
            raise ObstacleError(f'{what}: radius must be > 0 m, got {self.radius}')
        try:
            check_position(centre, f'{what} centre')
            check_range(velocity, -MAX_COORDINATE_M, MAX_COORDINATE_M, f'{what} velocity', 'm/s')
            check_range(radius, MIN_STD_M, MAX_COORDINATE_M, f'{what} radius', 'm')
        except RangeError as e:
            raise ObstacleError(str(e)) from None
        object.__setattr__(self, 'centre', centre)
        object.__setattr__(self, 'velocity', velocity)
        object.__setattr__(self, 'radius', radius)

    def centres(self, times: ArrayLike) -> np.ndarray:
        """
        Centre (T, 3) m at ``times`` (T,) seconds from the trajectory start.

        Parameters
        ----------
        times : array, shape (T,)
            Seconds from the trajectory start.

        Returns
        -------
        centres : array, shape (T, 3)
            The centre at each time, metres, world frame.

        """
        return self.centre + np.asarray(times, dtype=float)[:, None] * self.velocity


@dataclass(frozen=True)
class AvoidanceConfig:
    """
    margin: clearance (m) the mean keeps from every sphere; level.

    Largest collision probability (per phase) accepted; max_sigma: largest Mahalanobis move of the
    weights (learned std) accepted; n_phases: phases checked, evenly spaced in [0, 1]; max_iter:
    rounds of pseudo-observations; obs_std_fraction: std of a pseudo-observation along its push, as
    a fraction of the predicted std there.
    """

    margin: float = 0.02
    level: float = 0.05
    max_sigma: float = 3.0
    n_phases: int = 101
    max_iter: int = 25
    obs_std_fraction: float = 0.2

    def __post_init__(self) -> None:
        checks = {
            'margin': self.margin >= 0,
            'level': 0 < self.level < 0.5,
            'max_sigma': self.max_sigma > 0,
            'n_phases': is_integer(self.n_phases) and self.n_phases >= 2,
            'max_iter': is_integer(self.max_iter) and self.max_iter >= 1,
            'obs_std_fraction': self.obs_std_fraction > 0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ObstacleError(
                'avoidance settings out of range:'
                f' {", ".join(f"{k}={getattr(self, k)}" for k in bad)} (margin >= 0 m, 0 < level <'
                ' 0.5, max_sigma > 0, n_phases an int >= 2, max_iter an int >= 1,'
                ' obs_std_fraction > 0)'
            )

    @property
    def phases(self) -> np.ndarray:
        return np.linspace(0.0, 1.0, self.n_phases)


@dataclass(frozen=True)
class ModeAvoidance:
    """
    One mode's avoidance.

    Per obstacle (O,): largest collision probability and smallest mean clearance (m, distance to
    the surface; < 0 inside) before and after; sigma: Mahalanobis move of the weights; via_points:
    the repulsive pseudo-observations; model: the avoided single-mode TPProMP (the original mode
    when nothing had to move, or when infeasible).
    """

    component: int
    weight: float
    model: TPProMP
    feasible: bool
    sigma: float
    probability_before: np.ndarray
    probability: np.ndarray
    clearance_before: np.ndarray
    clearance: np.ndarray
    via_points: tuple[ViaPoint, ...] = ()
    reason: str = ''

    @property
    def score(self) -> float:
        """Log prior weight - sigma^2 / 2 (-inf when infeasible)."""
        return np.log(max(self.weight, 1e-300)) - 0.5 * self.sigma**2 if self.feasible else -np.inf


@dataclass(frozen=True)
class ObstacleResult:
    """
    The obstacle-aware model (feasible modes, re-weighted, chosen first).

    The chosen component index of the original model, every mode's :class:`ModeAvoidance` (original
    component order) and why it was chosen.
    """

    model: TPProMP
    chosen: int
    modes: tuple[ModeAvoidance, ...] = field(default_factory=tuple)
    explanation: str = ''


def _directions(
    mean_xyz: np.ndarray, centres: np.ndarray, cov_xyz: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """
    Return unit vectors (O, T, 3) from the centres (O, T, 3) to the mean (T, 3).

    And the distances (O, T) m.

    Where the mean sits on a centre the direction is the one of largest predicted variance (cov (T,
    3, 3)):
    the cheapest way out under the learned variability.
    """
    diff = mean_xyz[None] - centres
    dist = np.linalg.norm(diff, axis=-1)
    on_centre = dist < 1e-9
    u = diff / np.where(on_centre, 1.0, dist)[..., None]
    if on_centre.any():
        principal = np.linalg.eigh(cov_xyz)[1][..., -1]  # (T, 3)
        u = np.where(on_centre[..., None], principal[None], u)
    return u, dist


def _spread(u: np.ndarray, cov_xyz: np.ndarray) -> np.ndarray:
    """Predicted std (O, T) m along the directions u (O, T, 3)."""
    return np.sqrt(np.maximum(np.einsum('oti,tij,otj->ot', u, cov_xyz, u), 1e-24))


def _slab(dist: np.ndarray, s: np.ndarray, radii: np.ndarray) -> np.ndarray:
    # ndtr is the standard normal CDF without scipy.stats' per-call overhead (it runs every round)
    return ndtr((radii[:, None] - dist) / s) - ndtr((-radii[:, None] - dist) / s)


def _centres(
    obstacles: Sequence[Obstacle], phases: ArrayLike, duration: float
) -> tuple[np.ndarray, np.ndarray]:
    times = np.asarray(phases, dtype=float) * duration
    return np.stack([o.centres(times) for o in obstacles]), np.array([o.radius for o in obstacles])


def collision_probability(
    mean: ArrayLike,
    cov: ArrayLike,
    phases: ArrayLike,
    obstacles: Sequence[Obstacle],
    duration: float,
) -> np.ndarray:
    """
    Slab upper bound on P(position inside obstacle) per obstacle and phase, (O, T).

    mean (T, D) m and cov (T, D, D) m^2 of a prediction at ``phases`` (T,);
    obstacles move over ``duration`` seconds (phase 1).

    Parameters
    ----------
    mean : array, shape (T, D)
        Predicted mean, positions first, metres.
    cov : array, shape (T, D, D)
        Predicted covariance, m^2.
    phases : array, shape (T,)
        Phases of the prediction in [0, 1].
    obstacles : sequence of Obstacle
        The O spheres.
    duration : float
        Seconds from phase 0 to phase 1.

    Returns
    -------
    probability : array, shape (O, T)
        The bound per obstacle and phase.

    """
    centres, radii = _centres(obstacles, phases, duration)
    cov = np.asarray(cov, dtype=float)[:, :3, :3]
    u, dist = _directions(np.asarray(mean, dtype=float)[:, :3], centres, cov)
    return _slab(dist, _spread(u, cov), radii)


def clearance(
    mean: ArrayLike, phases: ArrayLike, obstacles: Sequence[Obstacle], duration: float
) -> np.ndarray:
    """
    Distance (m) of the mean (T, D) to each obstacle's surface per phase, (O, T).

    Negative inside.

    Parameters
    ----------
    mean : array, shape (T, D)
        Predicted mean, positions first, metres.
    phases : array, shape (T,)
        Phases of the mean in [0, 1].
    obstacles : sequence of Obstacle
        The O spheres.
    duration : float
        Seconds from phase 0 to phase 1.

    Returns
    -------
    clearance : array, shape (O, T)
        Distance to each surface, metres.

    """
    centres, radii = _centres(obstacles, phases, duration)
    return (
        np.linalg.norm(np.asarray(mean, dtype=float)[None, :, :3] - centres, axis=-1)
        - radii[:, None]
    )


def single_mode(model: TPProMP, component: int) -> TPProMP:
    """
    Return component ``component`` of ``model`` as a one-mode TPProMP.

    Frames, objects and duration are the model's.
    """
    return model.replaced([model.components[component]], [1.0])


def _weight_sigma(before: ProMP, after: ProMP, L: np.ndarray) -> float:
    """
    Mahalanobis length of the mean shift of the weights.

    Under the original weight covariance (Cholesky L).
    """
    # LAPACK directly: solve_triangular's input checks cost more than the solve at this size
    shift, _ = dtrtrs(L, after.mean - before.mean, lower=1)  # L's diagonal is positive
    return float(np.linalg.norm(shift))


def _pseudo_observation(
    phase: float,
    centre: np.ndarray,
    u: np.ndarray,
    distance: float,
    s: float,
    config: AvoidanceConfig,
) -> ViaPoint:
    """
    Return a ViaPoint at centre + u * distance.

    Std obs_std_fraction * s along u and FREE_VAR across.
    """
    obs_var = max(config.obs_std_fraction * s, MIN_OBS_STD) ** 2
    uu = np.outer(u, u)
    return ViaPoint(
        phase=float(phase),
        position=centre + distance * u,
        cov=obs_var * uu + FREE_VAR * (np.eye(3) - uu),
    )


def avoid_mode(
    model: TPProMP,
    object_poses: Mapping[str, RigidTransform],
    obstacles: Sequence[Obstacle],
    component: int = 0,
    config: AvoidanceConfig = AvoidanceConfig(),
) -> ModeAvoidance:
    """
    Negative conditioning of one mixture component against ``obstacles`` (module docstring).

    A ModeAvoidance.

    Never raises for an unavoidable obstacle: ``feasible`` is False and ``reason`` says why.
    """
    mode = single_mode(model, component)
    phases = config.phases
    centres, radii = _centres(obstacles, phases, model.duration)
    k_p = -ndtri(config.level)  # norm.isf(level), without scipy.stats' per-call overhead

    def measure(m: TPProMP) -> tuple[np.ndarray, ...]:
        mean, cov = m.predict(object_poses, phases)
        u, dist = _directions(mean[:, :3], centres, cov[:, :3, :3])
        s = _spread(u, cov[:, :3, :3])
        need = radii[:, None] + np.maximum(config.margin, k_p * s)
        return (
            u,
            dist,
            s,
            need - dist,
            _slab(dist, s, radii).max(axis=1),
            (dist - radii[:, None]).min(axis=1),
        )

    u, dist, s, short, prob0, clear0 = measure(mode)
    weight = float(model.mixture_weights[component])

    def report(
        m: TPProMP,
        feasible: bool,
        sigma: float,
        prob: np.ndarray,
        clear: np.ndarray,
        targets: Mapping[tuple[Any, int], tuple[Any, Any, Any]],
        reason: str,
    ) -> ModeAvoidance:
        vias = tuple(
            _pseudo_observation(phases[t], centres[o, t], uo, d, so, config)
            for (o, t), (uo, d, so) in targets.items()
        )
        return ModeAvoidance(
            component, weight, m, feasible, sigma, prob0, prob, clear0, clear, vias, reason
        )

    # (obstacle, phase index) -> (push direction, distance from centre m, std m)
    targets: dict[tuple[Any, int], tuple[Any, Any, Any]] = {}
    current, sigma, prob, clear, L = mode, 0.0, prob0, clear0, None
    for _ in range(config.max_iter):
        if not (short > CLEARANCE_TOL).any():
            return report(
                current,
                True,
                sigma,
                prob,
                clear,
                targets,
                'clear' if not targets else f'pushed at {len(targets)} phase(s)',
            )
        for o in np.flatnonzero((short > CLEARANCE_TOL).any(axis=1)):
            t = int(np.argmax(short[o]))
            if (o, t) in targets:
                uo, d, so = targets[o, t]
                targets[o, t] = (uo, d + short[o, t] + CLEARANCE_TOL, so)
            else:
                targets[o, t] = (u[o, t], radii[o] + max(config.margin, k_p * s[o, t]), s[o, t])
        vias = [
            _pseudo_observation(phases[t], centres[o, t], uo, d, so, config)
            for (o, t), (uo, d, so) in targets.items()
        ]
        current = mode.condition(object_poses, vias)
        if L is None:  # factor once per mode: every round measures against the same covariance
            L = np.linalg.cholesky(mode.components[0].cov)
        sigma = _weight_sigma(mode.components[0], current.components[0], L)
        u, dist, s, short, prob, clear = measure(current)
        if sigma > config.max_sigma:
            worst = int(np.argmax(short.max(axis=1)))
            reason = (
                f'needs a {sigma:.2f}-sigma move of the weights (max_sigma {config.max_sigma}) to'
                f' clear {obstacles[worst].name!r}'
            )
            return report(mode, False, sigma, prob0, clear0, targets, reason)
    if (short > CLEARANCE_TOL).any():
        reason = (
            f'not clear after {config.max_iter} rounds (largest shortfall {short.max():.4f} m)'
        )
        return report(mode, False, sigma, prob0, clear0, targets, reason)
    return report(current, True, sigma, prob, clear, targets, f'pushed at {len(targets)} phase(s)')


def _mode_table(modes: Iterable[ModeAvoidance]) -> str:
    """Return one text line on every mode: prior, collision probability before and after."""
    return '; '.join(
        f'mode {m.component} (prior {m.weight:.2f}): collision p {m.probability_before.max():.3f}'
        f' -> {"%.3f" % m.probability.max() if m.feasible else "infeasible"}, '
        f'move {m.sigma:.2f} sigma, {m.reason}'
        for m in modes
    )


def _feasible_model(
    model: TPProMP,
    modes: Sequence[ModeAvoidance],
    order: Sequence[ModeAvoidance],
    n_obstacles: int,
) -> TPProMP:
    """Return the model of the feasible modes (``order``), re-weighted by their scores."""
    if len(order) == len(modes) and not any(m.via_points for m in modes):
        return model  # no mode had to move: exactly the original model
    scores = np.array([m.score for m in order])
    weights = np.exp(scores - scores.max())
    return model.replaced([m.model.components[0] for m in order], weights / weights.sum(),
                          summary={**model.summary, 'obstacles': n_obstacles})


def avoid_obstacles(
    model: TPProMP,
    object_poses: Mapping[str, RigidTransform],
    obstacles: Iterable[Obstacle],
    config: AvoidanceConfig = AvoidanceConfig(),
) -> ObstacleResult:
    """
    Obstacle-aware version of ``model`` for this scene.

    Every mode avoided, the best chosen (module docstring).

    obstacles: list of :class:`Obstacle` (empty: the model unchanged).  Returns an
    :class:`ObstacleResult`; raises :class:`InfeasibleObstacleError` when no mode is feasible.
    """
    obstacles = list(obstacles)
    for i, o in enumerate(obstacles):
        if not isinstance(o, Obstacle):
            raise ObstacleError(f'obstacle {i}: expected an Obstacle, got {type(o).__name__}')
    if not obstacles:
        chosen = int(np.argmax(model.mixture_weights))
        return ObstacleResult(model, chosen, (), 'no obstacles')
    modes = tuple(
        avoid_mode(model, object_poses, obstacles, c, config) for c in range(model.n_components)
    )
    order = sorted((m for m in modes if m.feasible), key=lambda m: -m.score)
    table = _mode_table(modes)
    if not order:
        result = ObstacleResult(model, -1, modes, f'no mode avoids the obstacles: {table}')
        raise InfeasibleObstacleError(
            f'no collision-free prediction within the learned variability: {table}', result
        )
    best = order[0]
    result_model = _feasible_model(model, modes, order, len(obstacles))
    explanation = (
        f'chose mode {best.component}: highest prior x exp(-sigma^2/2) among '
        f'{len(order)} feasible of {len(modes)} mode(s); {table}'
    )
    return ObstacleResult(result_model, best.component, modes, explanation)
