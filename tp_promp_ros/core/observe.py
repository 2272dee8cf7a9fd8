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
Online prediction: follow a motion from its first observed samples (:func:`observe`).

Four steps, for a scene (object poses) and the gripper states y_i seen at times t_i (s from
the motion start):

1. **Phase and speed** (eq. O1).  The phase is z = t / T for the motion's unknown duration T.
   Over a grid of durations, with the training durations as a log-normal prior p(T) given
   T >= t_n (the motion has lasted t_n and is still being followed), each
   candidate T and mode c is scored by N(y; mu_c(t / T), Sigma_c(t / T)), component c's
   *joint* distribution of the observed positions in the world: each frame's joint marginal
   over the observed phases (weights integrated out, eq. 8) mapped to the world and the frames
   fused by one product of Gaussians (eq. 9), so the observation is scored once, not once per
   frame.  The duration is the median of the generalised posterior p(T) p(y | T)^eta, the
   learning rate eta in [0, 1] chosen by leave-one-demo-out phase error (step 3; SafeBayes,
   Grunwald 2012): a covariance learned from a few demos is overconfident about the shape of
   the motion (its log-likelihood spans hundreds to thousands of nats over the durations, so
   the rates reach down to 4^-7), and eta = 0 (the prior) is kept when the observation
   misleads the held-out demos.  The median, not the mode: the loss is the absolute phase
   error |t_n / T - z_n|, whose posterior expectation the median of the phase t_n / T
   minimises, and that is t_n over the median of T (t_n / T is monotone in T).  The mixture
   weights are p(c | y) = sum_T p(c, T | y) (the mode being executed is recognised), or those
   of the latest sample alone (eq. O4).
2. **Conditioning** (eq. O2).  The stacked weights are conditioned on the latest k samples
   (the last one alone, or all of them) as via-points (eq. 10-11) with the observation
   covariance s R sigma^2 I: every frame receives a copy of the same observation, so each
   copy carries 1 / R of its information (R frames; the product of the R conditioned frames
   then counts it once, a power likelihood), and s is the trust in it.  The last sample
   alone says where the motion is now; the earlier ones add what the weight covariance
   learned from a few demos couples to the start, which held-out demos often find misleading
   about the rest.  Either plainly, or keeping the end: the update is confined to the weight
   directions the end state (phase 1, in every frame) does not see.  With
   P = I - Sigma_w H_e^T (H_e Sigma_w H_e^T)^-1 H_e (H_e: the rows of Phi at phase 1),
   mu_w' = mu_w + P Sigma_w H^T S^-1 (y - H mu_w) and
   Sigma_w' = Sigma_w - P Sigma_w H^T S^-1 H Sigma_w P^T, S = H Sigma_w H^T + Sigma_y: eq. 10-11
   with Sigma_w H^T replaced by the weight covariance given the end, P Sigma_w.  Then
   H_e mu_w' = H_e mu_w and H_e Sigma_w' H_e^T = H_e Sigma_w H_e^T (H_e P = 0): the goal the
   object frames know stays as learned, while the rest of the motion follows the observation.
3. **Trust from the training demos** (eq. O3, :func:`calibrate_observation`).  s, k and
   whether the end is kept are chosen by leave-one-demo-out on the training demos, the way
   ``fit_auto`` chooses its settings: each demo's first 10, 30 and 50 % are observed by a
   model fit on the others (duration unknown; at most :data:`MAX_HELD_OUT` demos held out).
   The learning rate of eq. O1 is the simplest
   (eta = 0, then the smallest) within :data:`MARGIN` paired standard errors of the lowest
   mean phase error over all these cases (:func:`simplest_within_margin`).  Then, among no
   conditioning and :data:`SAMPLE_COUNTS` x :data:`TRUST_SCALES` x (end kept, plain) whose
   mean end error plus :data:`MARGIN` paired standard errors is at most the static
   prediction's at every fraction (:func:`keeps_end`), a plain one only if every plain one of
   its s is (:func:`plain_keeps_end`), the simplest candidate (no conditioning, then fewer
   samples, less trust, the end kept before plain) within :data:`MARGIN` paired standard
   errors of the lowest mean rest-of-motion error over all the cases, every fraction's, is
   kept (:func:`simplest_within_margin`).  Why: with
   5 - 8 demos the learned start -> end correlations are partly noise (the plain update drags
   the goal: issue 21), yet on some tasks they are real and the plain update improves the
   end as well; which holds is a property of the demos, which only held-out demos measure,
   and a margin keeps a choice the held-out demos cannot tell from no conditioning from being
   taken.  Every fraction and sample count: the plain update at a trust moves the goal
   through the same correlations whatever was observed, so held-out ends that a fraction
   (or the last sample) leaves as good and another (or all samples) makes worse say those
   correlations are chance, not that the first is safe.  One choice for every fraction:
   the cases of all three fractions make it (6 held-out demos give 18, not 6), where a
   choice per fraction from 6 cases each did not carry over to new motions (issue 21).
4. **Mode evidence** (eq. O4, chosen in :func:`calibrate_observation`).  Either all the
   observed samples (eq. O1) or the latest one:
   p(c | y_n) = sum_T p(c) p(T) N(y_n; mu_c(t_n / T), Sigma_c(t_n / T)) / p(y_n), y_n its
   position, or for a 7-D model observed with orientation its whole state (modes can differ
   in how the gripper turns: :func:`latest_state_log_likelihood`).  With a
   few demos per mode the joint density of eq. O1 is confidently wrong: each mode's
   covariance, learned from 2 - 4 demos, predicts every sample from the earlier ones far
   more tightly than a new motion follows (on a pouring split the right mode's sequential
   terms log p(y_i | y_<i, c) cost 3900 nats over six samples of the carry whose own
   marginal densities cost 115), and how the motion went before says little about the mode
   it is heading for; where it is now does.  Kept: the simplest (all samples, then the
   latest) within :data:`MARGIN` paired standard errors of the lowest mean held-out mode
   log loss, -log p(c* | y), c* the held-out demo's nearest mode (:func:`nearest_mode`),
   over the same held-out demos and fractions as step 3; a proper scoring rule, so a mode
   weight of 1 on the wrong mode costs what it should.  The re-weighted modes end either
   where each mode's demos did or, all of them, at the static prediction's end position
   (:func:`static_end`: every frame's end shifted by the same world displacement, through
   the RBF weights alone, so the path moves only within the last basis widths): a mode
   learns its end from 2 - 4 demos, partly by chance, where all the modes of a task end at
   the goal the object frames give.  Kept: the static end unless each mode's own has the
   lower mean held-out end error of the re-weighted, unconditioned modes by more than
   :data:`MODE_END_MARGIN` = 2 paired standard errors (:data:`MODE_ENDS`,
   :func:`simplest_within_margin`), not :data:`MARGIN`'s 0.75: a choice of two, where the
   static end is what the task asks not to make worse, and 0.75 standard errors are beaten
   by chance alone in one case of four (P(z > 0.75) = 0.23; 6 of 30 pouring splits took the
   modes' own ends, the end then 1.01x the static one's), 2 in one of 44; modes that end at
   different goals beat it by far (a test: 0.3 m apart).

Units: seconds, metres, quaternions (x, y, z, w); phases in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, partial
import math
import time
from typing import Any, Callable, cast, Mapping, Sequence, TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .demos import (check_position, Demo, is_integer, MAX_DURATION_S, MIN_DURATION_S,
                    real_array, real_number, states_at, unit_quaternions)
from .errors import FrameError, TPProMPError
from .frames import RigidTransform
from .fusion import gain_step
from .metrics import position_distance, quaternion_distance
from .promp import ProMP, ViaPointUpdate

if TYPE_CHECKING:  # for the annotations only: tppromp imports this module (TPProMP.observe)
    from .tppromp import TPProMP

#: Durations on the phase grid of eq. O1, evenly spaced in log duration over +/- GRID_SIGMAS
#: standard deviations of the training durations' log-normal prior (from the last observed
#: time up, once that is past the grid's shortest), 0.3 of them apart or closer: the
#: median is read between them (:func:`median_duration`), so a finer grid changed no phase
#: error by more than 0.001 (41 on bench/bench_online.py, README) at twice the likelihood's cost.
N_DURATIONS, GRID_SIGMAS = 21, 3.0
#: Smallest standard deviation of the log duration (5 %): demos of equal durations still
#: leave the speed of a new motion open.
MIN_LOG_SPREAD = 0.05
#: Most samples the observation keeps (evenly spaced, the first and the last always): samples
#: closer in phase than the basis functions carry no more about the weights than their noise.
#: Nor more densely than the training demos were sampled (``summary['sample_period_s']``): the
#: trust and the duration's learning rate are calibrated on observations at that density
#: (eq. O3), where a faster stream would count the same motion more times.
MAX_OBSERVED = 16
#: Trust scales s of eq. O2 the leave-one-demo-out rule chooses among (variance factors on
#: the model's own noise).
TRUST_SCALES = (1.0, 4.0, 16.0, 64.0, 256.0, 1024.0, 4096.0, 16384.0)
#: Numbers k of the latest observed samples eq. O2 conditions on that the leave-one-demo-out
#: rule chooses among, simplest first: the last one alone, or all of them (None).
SAMPLE_COUNTS = (1, None)
#: Learning rates of the duration's generalised posterior p(T) p(y | T)^rate (eq. O1) the
#: leave-one-demo-out rule chooses among, simplest first: 0 (the prior alone), then 4^-7 .. 1.
DURATION_RATES = (0.0, *(4.0**-k for k in range(7, -1, -1)))
#: Paired standard errors within which the simplest trust is taken, as ``fit_auto``'s
#: ``auto_margin`` (core/auto.py MARGIN) takes the simplest settings.
MARGIN = 0.75
#: Paired standard errors by which each mode's own end must beat the static end on the
#: held-out demos to be kept (eq. O4): a departure from the end the task asks to keep, which
#: :data:`MARGIN` would take by chance in one case of four (module docstring, step 4).
MODE_END_MARGIN = 2.0
#: Mode evidence of eq. O4 the leave-one-demo-out rule chooses among, simplest first: all the
#: observed samples (eq. O1), the latest one.
MODE_EVIDENCE = ('all', 'latest')
#: Ends of a mixture's modes after the observation re-weighs them (eq. O4) the
#: leave-one-demo-out rule chooses among, simplest first: the static prediction's end position
#: (every mode moved to it, :func:`static_end`), each mode's own.
MODE_ENDS = ('static', 'own')
#: Observed fractions of each held-out demo in :func:`calibrate_observation`.
CALIBRATION_FRACTIONS = (0.1, 0.3, 0.5)
#: Most demos :func:`calibrate_observation` holds out, as ``fit_auto`` makes at most 10 folds
#: (core/auto.py MAX_FOLDS): holding out each of 50 demos took 13.9 s.
MAX_HELD_OUT = 10
#: Phases the calibration measures errors at (the rest: those after the observed fraction).
ERROR_PHASES = np.linspace(0.0, 1.0, 51)
TRUST_KEY = 'observation_trust'
#: m: an end error counts as the static one's within this (rounding; the end-keeping update
#: leaves the end as it is up to it).
END_TOLERANCE = 1e-9
#: c of :func:`gaussian_log_density`'s bordered matrix: a squared residual above it has a
#: density of exp(-5e299), zero.
BORDER = 1e300


@dataclass(frozen=True)
class Trust:
    """
    How far an observation is trusted (eq. O2).

    The variance scale s, whether the end is kept and the number k of the latest samples
    conditioned on (None: all).
    """

    scale: float
    keep_end: bool
    samples: int | None = None

    def __post_init__(self) -> None:
        """Refuse a scale that is not a positive number, a keep_end not a bool, a count < 1."""
        scale, samples = real_number(self.scale), self.samples
        if scale is None or not (math.isfinite(scale) and scale > 0):
            raise TPProMPError(f'Trust: scale must be a finite number > 0, got {self.scale!r}')
        if not isinstance(self.keep_end, (bool, np.bool_)):
            raise TPProMPError(f'Trust: keep_end must be a bool, got {self.keep_end!r}')
        if samples is not None and not (is_integer(samples) and samples >= 1):
            raise TPProMPError(f'Trust: samples must be None (all) or an int >= 1, got '
                               f'{samples!r}')

    @property
    def latest(self) -> slice:
        """Return the slice of the observed samples conditioned on: the latest k (None: all)."""
        return slice(None if self.samples is None else -self.samples, None)

    def label(self) -> str:
        """Return e.g. 's=16, end kept, last 1'."""
        last = '' if self.samples is None else f', last {self.samples}'
        return f"s={self.scale:g}{', end kept' if self.keep_end else ''}{last}"


#: The trust of a model never calibrated: the observation counted once, the end kept.
DEFAULT_TRUST = Trust(1.0, True)


def is_fraction(value: Any) -> bool:
    """Tell whether ``value`` is an observed fraction of a motion: a number in (0, 1)."""
    return (v := real_number(value)) is not None and 0 < v < 1


def is_rate(value: Any) -> bool:
    """Tell whether ``value`` is a learning rate of the duration posterior: a number in [0, 1]."""
    return (v := real_number(value)) is not None and 0 <= v <= 1


def checked_trust(trust: Trust | None | str) -> Trust | None | str:
    """Return :func:`observe`'s ``trust``, or raise TPProMPError saying what it may be."""
    if trust is None or isinstance(trust, Trust) or (isinstance(trust, str)
                                                     and trust == 'calibrated'):
        return trust
    raise TPProMPError(f"observe: trust must be 'calibrated', None (no conditioning) or a "
                       f'Trust, got {trust!r}')


@dataclass(frozen=True)
class Observation:
    """
    What :func:`observe` makes of an observed motion start.

    Attributes
    ----------
    model : TPProMP
        The model conditioned on the observation (eq. O2), its mixture weights
        ``mode_weights`` and its duration ``duration``; meant for the same object poses.
    phase : float
        Estimated phase of the last observed sample, t_n / duration, in [0, 1].
    duration : float
        Estimated (or given) duration of the whole motion, s.
    log_likelihood : float
        log p(y) of the observation under the model, the durations (if estimated) and
        modes integrated out (eq. O1); computed when first read if nothing else read the
        joint density of all the samples (a duration of the prior alone, eq. O1 at rate 0,
        and the modes weighed by the latest sample, eq. O4): it is most of an update's cost.
    mode_weights : array, shape (C,)
        p(c | y), the mixture weights after the observation: of all the samples (eq. O1) or,
        as calibrated, of the latest one (eq. O4).
    phases : array, shape (n,)
        The phases of the samples used (at most :data:`MAX_OBSERVED`).
    trust : Trust or None
        The trust used (eq. O2); None: not conditioned (phase and modes only).

    """

    model: TPProMP
    phase: float
    duration: float
    mode_weights: np.ndarray
    phases: np.ndarray
    trust: Trust | None
    log_likelihood_of: Callable[[], float] = field(repr=False, compare=False)

    @cached_property
    def log_likelihood(self) -> float:  # noqa: D102 (the class's Attributes)
        return self.log_likelihood_of()


def _checked(model: TPProMP, times: ArrayLike, states: ArrayLike) -> tuple[np.ndarray, ...]:
    """
    Return times (n,) and states (n, 3 or 7), checked, copied and thinned (:data:`MAX_OBSERVED`).

    Copies: an Observation reads them again when its log-likelihood is first read.  States
    (n, 3) of a 7-D model are positions alone (conditioned on as such); quaternions must be
    unit, as a demo's (to 1e-2), and are normalised.
    """
    def reals(what: str, values: ArrayLike) -> np.ndarray:
        a = real_array(values)  # a copy
        if a is None:
            raise TPProMPError(f'observe: {what}: expected real numbers, got {values!r:.100}')
        return a
    t, y = np.atleast_1d(reals('times', times)), reals('states', states)  # one time: a number
    if (t.ndim != 1 or y.ndim != 2 or y.shape[0] != t.shape[0] or y.shape[1] not in (3, 7)
            or not len(t)):
        raise TPProMPError(
            f'observe: expected times (n,) and states (n, 3) or (n, 7) with n >= 1, got '
            f'{t.shape} and {y.shape}'
        )
    for what, values in (('times', t), ('states', y)):
        bad = ~np.isfinite(values.reshape(len(t), -1)).all(axis=1)
        if bad.any():
            raise TPProMPError(f'observe: {what} not finite at sample {int(np.argmax(bad))}')
    back = np.flatnonzero(np.diff(t) < 0)
    if t[0] < 0 or len(back):
        where = (f'{t[0]:.9g} s at sample 0' if t[0] < 0 else
                 f'{t[back[0] + 1]:.9g} s at sample {back[0] + 1} after {t[back[0]]:.9g} s')
        raise TPProMPError('observe: times must be seconds from the motion start, '
                           f'non-decreasing and >= 0; got {where}')
    if t[-1] > MAX_DURATION_S:  # a motion lasts no longer than a demo may
        raise TPProMPError(f'observe: times must be within {MAX_DURATION_S:g} s of the motion '
                           f'start (the longest demo duration); got {t[-1]:.9g} s')
    check_position(y[:, :3], 'observe: states')
    y = y[:, :model.dim]  # a position-only model uses the positions
    if y.shape[1] == 7:
        y[:, 3:], problem = unit_quaternions(y[:, 3:])
        if problem:
            raise TPProMPError(f'observe: states: {problem}')
    period = model.summary.get('sample_period_s')
    # over the span observed: a stream timed from before its first sample (the node's, from
    # the model's onset) is no more samples at the demos' density than its span holds; a
    # span of MAX_OBSERVED periods or more is compared, not divided (a period stored as 1e-320
    # s would overflow)
    span = t[-1] - t[0]
    kept = (MAX_OBSERVED if not period or span >= MAX_OBSERVED * period
            else min(MAX_OBSERVED, max(2, round(span / period) + 1)))
    if len(t) > kept:
        keep = np.round(np.linspace(0, len(t) - 1, kept)).astype(int)
        t, y = t[keep], y[keep]
    return t, y


def logsumexp(a: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """
    Return the log of the sum of exp over ``axis`` (all: None), as scipy.special's.

    For the finite log densities of eq. O1, shifted by their maximum: scipy's own takes
    ~0.1 ms a call in its array-API layer, and an update makes four.

    Parameters
    ----------
    a : array, shape (...)
        Finite log values.
    axis : int, optional
        The axis summed over; default all.

    Returns
    -------
    array or float
        a's shape without ``axis`` (a float for None).

    """
    top = np.max(a, axis=axis, keepdims=True)
    return np.squeeze(top, axis=axis) + np.log(np.sum(np.exp(a - top), axis=axis))


def duration_grid(model: TPProMP, t_last: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the candidate durations (G,) s and their log prior mass (G,) (eq. O1).

    The prior is log-normal with the mean and the predictive spread, sd sqrt(1 + 1 / N) (at
    least :data:`MIN_LOG_SPREAD`), of the N training durations' logs (``summary['durations_s']``;
    a model without them has the spread's floor around its duration), given T >= t_last: the
    motion has lasted t_last and is still followed.  So the grid starts at t_last once that is
    past its shortest duration, and spans at least one standard deviation above it (past the
    prior's +3, the truncated density one deviation further is under e^-3.5 of its value at
    t_last).  Why truncate rather than raise the shorter durations to t_last: raised, their
    mass placed the motion at phase 1 while it went on (with the prior alone, as soon as t_last
    passed its median); conditioned, the phase nears 1 as the motion outlasts the prior.  On
    ``bench_online.py``'s recordings at 70 and 90 % observed (30 splits of four tasks, seeds 0 -
    29 and 30 - 59) the phase error fell in all 16 cells (at 90 %, 0.114 -> 0.090 on
    pick_place, seeds 0 - 29); at 50 % and less the phase errors moved by 0.003 at most and
    the rest ratios by 0.016 (pouring at 50 %, seeds 30 - 59, 0.741 -> 0.725).
    """
    durations = np.asarray(model.summary.get('durations_s') or [model.duration], dtype=float)
    logs = np.log(durations)
    spread = logs.std(ddof=1) * math.sqrt(1 + 1 / len(logs)) if len(logs) > 1 else 0.0
    sd = max(spread, MIN_LOG_SPREAD)
    shortest = max(-GRID_SIGMAS, (math.log(t_last) - logs.mean()) / sd if t_last > 0 else -np.inf)
    u = np.linspace(shortest, max(GRID_SIGMAS, shortest + 1.0), N_DURATIONS)
    # even steps in log T: the prior mass of a cell is proportional to the density in log T,
    # normalised over the grid (given T >= t_last); t_last's own rounded up to it
    return (np.maximum(np.exp(logs.mean() + sd * u), t_last),
            -0.5 * u**2 - logsumexp(-0.5 * u**2))


def joint_log_likelihood(
    model: TPProMP, object_poses: Mapping[str, RigidTransform], phases: np.ndarray,
    positions: np.ndarray,
) -> np.ndarray:
    """
    Return log N(y; mu_c, Sigma_c) (C, G) of the observed positions per component (eq. O1).

    Parameters
    ----------
    model : TPProMP
        The model.
    object_poses : dict of str to RigidTransform
        The scene.
    phases : array, shape (G, n)
        The samples' phases under each candidate duration.
    positions : array, shape (n, 3)
        The observed world positions, m.

    Returns
    -------
    array, shape (C, G)
        Per component and duration, the log density of the n positions jointly: each frame's
        joint marginal at the phases (Phi_r Sigma_w,rr Phi_r^T + Sigma_eps, eq. 8) in the
        world, the frames fused by one product of Gaussians (eq. 9).  Positions only: the
        quaternions' sign and scale would need a noise model of their own.

    """
    maps, offsets = model.state_maps(object_poses)
    maps, offsets = maps[:, :3, :3], offsets[:, :3]
    R, D, K = model.n_frames, model.dim, model.basis.n_features
    G, n = phases.shape
    psi = model.basis(phases.reshape(-1)).reshape(G, n, K)
    idx_n = np.arange(n)
    out = []
    for promp in model.components:
        mean = promp.mean.reshape(R, D, K)[:, :3]
        blocks = np.einsum('rdkref->rdkef', promp.cov.reshape(R, D, K, R, D, K))[:, :3, :, :3]
        # psi_i^T Sigma_w[r, d, e] psi_j as (G, R, n, n, 3, 3): matrix products, no einsum
        local_cov = (psi[:, None, None, None] @ blocks.transpose(0, 1, 3, 2, 4)[None]
                     @ np.swapaxes(psi, 1, 2)[:, None, None, None]).transpose(0, 1, 4, 5, 2, 3)
        local_cov[:, :, idx_n, idx_n] += np.einsum(
            'rd,de->rde', promp.noise_var.reshape(R, D)[:, :3], np.eye(3))[None, :, None]
        # to the world: A_r mu + b_r, A_r Sigma A_r^T per sample (eq. 8)
        local_mean = (psi @ mean.reshape(R * 3, K).T).reshape(G, n, R, 3).transpose(0, 2, 1, 3)
        world_mean = local_mean @ np.swapaxes(maps, 1, 2)[None] + offsets[None, :, None, :]
        A = maps[None, :, None, None]
        world_cov = (A @ local_cov @ np.swapaxes(A, -1, -2)).transpose(0, 1, 2, 4, 3, 5)
        precision = np.linalg.inv(world_cov.reshape(G, R, 3 * n, 3 * n))
        fused_cov = np.linalg.inv(precision.sum(axis=1))  # product of Gaussians (eq. 9)
        fused_cov = 0.5 * (fused_cov + np.swapaxes(fused_cov, -1, -2))
        fused_mean = np.einsum(
            'gab,gb->ga', fused_cov,
            np.einsum('grab,grb->ga', precision, world_mean.reshape(G, R, 3 * n)),
        )
        L = np.linalg.cholesky(fused_cov)
        r = np.linalg.solve(L, (positions.reshape(-1) - fused_mean)[..., None])[..., 0]
        logdet = 2 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum(axis=-1)
        out.append(-0.5 * ((r * r).sum(axis=-1) + logdet + 3 * n * math.log(2 * math.pi)))
    return np.array(out)


def gaussian_log_density(bordered: np.ndarray) -> np.ndarray:
    """
    Return the Gaussian log densities log N(r; 0, S) from the bordered matrices of r and S.

    -0.5 (|L^-1 r|^2 + 2 sum log diag L + N log 2 pi), S = L L^T, from one batched Cholesky
    factor, of the bordered matrix [[S, r], [r^T, c]]: its first N rows are L and its last
    row is [(L^-1 r)^T, sqrt(c - |L^-1 r|^2)] (forward substitution), so any c above
    |L^-1 r|^2 gives L^-1 r; c = :data:`BORDER`, far above the squared residual of any
    density that is not zero in floating point.  Only the lower triangle is read (as
    np.linalg.cholesky reads it): the last row r^T, not the last column.

    Parameters
    ----------
    bordered : array, shape (..., N + 1, N + 1)
        [[S, .], [r^T, c]] in its lower triangle, S symmetric positive definite.

    Returns
    -------
    array, shape (...,)
        log N(r; 0, S).

    """
    N = bordered.shape[-1] - 1
    L = np.linalg.cholesky(bordered)
    r = L[..., N, :N]
    logdet = 2 * np.log(np.diagonal(L[..., :N, :N], axis1=-2, axis2=-1)).sum(axis=-1)
    return -0.5 * ((r * r).sum(axis=-1) + logdet + N * math.log(2 * math.pi))


def _mirrored(lower: np.ndarray) -> np.ndarray:
    """Return the symmetric matrices (..., N, N) of these lower triangles."""
    return np.tril(lower) + np.swapaxes(np.tril(lower, -1), -1, -2)


def fused_log_likelihood(
    model: TPProMP, object_poses: Mapping[str, RigidTransform], phases: np.ndarray,
    positions: np.ndarray, latest: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """
    Return :func:`joint_log_likelihood` (C, G), computed without inverting a covariance.

    The same density by two identities, so that each duration and mode costs 2 R - 1 Cholesky
    factors of (3n + 1, 3n + 1) (:func:`gaussian_log_density`), R - 2 solves beyond two
    frames, and no inverse:

    * The frame map A_r acts on the dimensions and the basis on the features, so they
      commute: the world marginal of frame r is that of the weights mapped to the world,
      A_r mu_w,r + b_r and (A_r kron I_K) Sigma_w,rr (A_r kron I_K)^T (eq. 8), mapped once
      per scene, not once per duration and sample.
    * The product of the frames' Gaussians (eq. 9) is prod_r N(y; m_r, C_r) =
      Z N(y; m, C), so log N(y; m, C) = sum_r log N(y; m_r, C_r) - log Z, where, fusing the
      frames one by one (m, C of frames 1..r-1, then the Kalman form m + C S^-1 (m_r - m),
      C - C S^-1 C), log Z = sum_{r >= 2} log N(m_r - m; 0, S), S = C + C_r.

    The frames' covariances are formed in their lower block triangle only, dimensions
    b <= a (6 of the 9 blocks of n x n), straight into the bordered matrices: the Cholesky
    factor reads no more.  :func:`joint_log_likelihood` is the readable reference (tested
    equal to rounding); the arguments are its own: the model, the scene, the phases (G, n)
    under each candidate duration and the observed world positions (n, 3), m; the result is
    its (C, G).  ``latest``: also that of the latest sample alone (C, G) (eq. O4), from the
    rows and columns of its 3 dimensions in the same bordered matrices (a marginal of a
    Gaussian is its sub-block), not from a second pass over the basis and the frames.
    """
    maps, offsets = model.state_maps(object_poses)
    R, D, K, C = model.n_frames, model.dim, model.basis.n_features, model.n_components
    # every component's frames as one axis of F = C R, c R + r, each with the map of its frame:
    # one pass over the basis and the frames for all the modes, not one per mode
    F = C * R
    maps, offsets = np.tile(maps[:, :3, :3], (C, 1, 1)), np.tile(offsets[:, :3], (C, 1))
    G, n = phases.shape
    N, diagonal = 3 * n, np.arange(n)
    psi = model.basis(phases.reshape(-1)).reshape(G, n, K)
    psi_t = np.ascontiguousarray(np.swapaxes(psi, 1, 2))  # (G, K, n)
    y = positions.T.reshape(-1)
    last = np.append(np.arange(n - 1, N, n), N)  # the latest sample's rows a n + n - 1, the border
    mean = np.einsum('rad,rdk->rak', maps, np.concatenate(
        [c.mean.reshape(R, D, K)[:, :3] for c in model.components]))
    blocks = np.concatenate([np.einsum('rdkref->rdkef', c.cov.reshape(R, D, K, R, D, K))[
        :, :3, :, :3] for c in model.components])
    # A_r on either side, one einsum each (a three-operand one spends longer choosing its
    # order than computing)
    blocks = np.einsum('rakel,rbe->rakbl', np.einsum('rad,rdkel->rakel', maps, blocks), maps)
    noise = np.einsum('rad,rd,rbd->rab', maps, np.concatenate(
        [c.noise_var.reshape(R, D)[:, :3] for c in model.components]), maps)
    means = ((psi @ mean.reshape(F * 3, K).T).reshape(G, n, F, 3)
             + offsets[None, None]).transpose(0, 2, 3, 1).reshape(G, F, N)
    # per frame [[C_r, .], [(y - m_r)^T, BORDER]], C_r laid out dimension-major (a, i),
    # (b, j), as the positions y.T and the means; zeros above the diagonal
    bordered = np.zeros((G, F, N + 1, N + 1))
    for a in range(3):
        # psi_i^T B[r, a, b] psi_j for b <= a: one product over every duration's samples
        # and the frames, (G n, F (a + 1) K), then one per duration, (G, n F (a + 1), n)
        rows = psi.reshape(G * n, K) @ blocks[:, a, :, :a + 1].transpose(1, 0, 2, 3).reshape(
            K, F * (a + 1) * K)
        bordered[:, :, a * n:(a + 1) * n, :(a + 1) * n].reshape(G, F, n, a + 1, n)[...] = (
            rows.reshape(G, n * F * (a + 1), K) @ psi_t
        ).reshape(G, n, F, a + 1, n).transpose(0, 2, 1, 3, 4)
        for b in range(a + 1):  # + Sigma_eps in the world, independent between samples
            bordered[:, :, a * n + diagonal, b * n + diagonal] += noise[None, :, a, b, None]
    bordered[:, :, N, :N] = y - means
    bordered[:, :, N, N] = BORDER
    bordered, means = bordered.reshape(G, C, R, N + 1, N + 1), means.reshape(G, C, R, N)
    out = _fused_log_density(bordered, means).T
    if not latest:
        return out
    return out, _fused_log_density(bordered[..., last[:, None], last], means[..., last[:-1]]).T


def _fused_log_density(bordered: np.ndarray, means: np.ndarray) -> np.ndarray:
    """
    Return log N(y; m, C) (...,) of the frames' product (eq. 9) from their bordered matrices.

    bordered (..., R, N + 1, N + 1): [[C_r, .], [(y - m_r)^T, BORDER]] in the lower triangle;
    means (..., R, N): m_r.  sum_r log N(y; m_r, C_r) - log Z (:func:`fused_log_likelihood`).
    """
    R, N = means.shape[-2:]
    log_density = gaussian_log_density(bordered).sum(axis=-1)
    m, C = means[..., 0, :], bordered[..., 0, :N, :N]
    for r in range(1, R):
        S = bordered[..., r, :, :].copy()  # [[C + C_r, .], [(m_r - m)^T, BORDER]]
        S[..., :N, :N] += C
        S[..., N, :N] = means[..., r, :] - m
        log_density -= gaussian_log_density(S)
        if r + 1 < R:  # the solve reads whole matrices
            m, C = gain_step(m, _mirrored(C), means[..., r, :], _mirrored(S[..., :N, :N]))
    return log_density


def latest_state_log_likelihood(
    model: TPProMP, object_poses: Mapping[str, RigidTransform], phases: np.ndarray,
    state: np.ndarray,
) -> np.ndarray:
    """
    Return log N(y_n; mu_c(z), Sigma_c(z)) (C, G) of the latest sample's whole 7-D state (eq. O4).

    Position and orientation, under each mode's prediction at the candidate phases z (G,)
    (eq. 8 - 9, :meth:`TPProMP.predict_modes`: its quaternion mean normalised), the observed
    quaternion in the hemisphere of the mean (q and -q are one orientation); state (7,):
    position (m) and unit quaternion (x, y, z, w).  Why not the position alone
    (:func:`fused_log_likelihood`'s ``latest``): modes can differ in how the gripper turns
    more than in where it is.  At 30 % of the realistic pouring recordings
    (``bench_online.py``, 30 splits, seeds 0 - 29), p(c | y_n) put the mode nearest the truth
    first in 29 splits, by the position in 27.  One sample, so no noise model across samples
    is needed (:func:`joint_log_likelihood`'s reason to read positions only).
    """
    order = np.argsort(-model.mixture_weights, kind='stable')  # predict_modes' order
    out = np.empty((model.n_components, len(phases)))
    for c, mode in zip(order, model.predict_modes(object_poses, phases)):
        sign = np.where(mode.mean[:, 3:] @ state[3:] < 0, -1.0, 1.0)[:, None]
        bordered = np.zeros((len(phases), 8, 8))  # [[Sigma, .], [r^T, BORDER]]
        bordered[:, :7, :7] = mode.cov
        bordered[:, 7, :3] = state[:3] - mode.mean[:, :3]
        bordered[:, 7, 3:7] = sign * state[3:] - mode.mean[:, 3:]
        bordered[:, 7, 7] = BORDER
        out[c] = gaussian_log_density(bordered)
    return out


def latest_by_state(model: TPProMP, states: np.ndarray) -> bool:
    """
    Tell whether the latest sample's whole state weighs the modes (eq. O4), not its position.

    For a 7-D mixture observed with orientation, states (n, 3) or (n, 7): its modes can differ
    in how the gripper turns (:func:`latest_state_log_likelihood`).  One mode: there are no
    modes to weigh, and the position's comes with the joint density at no cost.
    """
    return model.dim == 7 and states.shape[1] == 7 and model.n_components > 1


def latest_log_likelihood(
    model: TPProMP, object_poses: Mapping[str, RigidTransform], phases: np.ndarray,
    states: np.ndarray,
) -> np.ndarray:
    """
    Return the latest sample's log-likelihoods (C, G) at its candidate phases (G,) (eq. O4).

    Of its whole state (:func:`latest_state_log_likelihood`) if :func:`latest_by_state`, else
    of its position (:func:`fused_log_likelihood` of the latest sample alone).
    """
    if latest_by_state(model, states):
        return latest_state_log_likelihood(model, object_poses, phases, states[-1])
    return cast(np.ndarray, fused_log_likelihood(  # latest=False: the array alone
        model, object_poses, phases[:, None], states[-1:, :3]))


def observation_noise(model: TPProMP, scale: float) -> tuple[float, float]:
    """
    Return the via-point std (m) and quaternion std of eq. O2: sqrt(s R sigma^2).

    sigma^2: the model's mean noise variance of the positions (and of the quaternion entries),
    over its frames and components.
    """
    noise = np.array([c.noise_var.reshape(model.n_frames, model.dim) for c in model.components])
    scaled = scale * model.n_frames
    if not math.isfinite(scaled * noise.max()):  # a finite s, but s R sigma^2 is not
        raise TPProMPError(f'observe: trust scale {scale:.6g} makes the observation noise '
                           f'(s R sigma^2) overflow; the calibration tries '
                           f'{min(TRUST_SCALES):g} to {max(TRUST_SCALES):g}')
    position = math.sqrt(scaled * noise[..., :3].mean())
    return position, (math.sqrt(scaled * noise[..., 3:].mean()) if model.dim == 7 else position)


def observe(
    model: TPProMP,
    object_poses: Mapping[str, RigidTransform],
    times: ArrayLike,
    states: ArrayLike,
    duration: float | None = None,
    trust: Trust | None | str = 'calibrated',
    ended: TPProMP | None = None,
) -> Observation:
    """
    Estimate phase, speed and mode from an observed motion start and condition on it (eq. O1-O4).

    Parameters
    ----------
    model : TPProMP
        The model; unchanged.
    object_poses : dict of str to RigidTransform
        The scene: every object's pose in the world.
    times : array_like, shape (n,)
        Seconds from the motion start of the observed samples, non-decreasing.
    states : array_like, shape (n, 3) or (n, 7)
        The observed gripper positions (m), optionally with unit quaternions (x, y, z, w) for
        a 7-D model (a 3-D model uses the positions only; a 7-D one given positions alone is
        conditioned on them alone).
    duration : float, optional
        The motion's duration (s), used as given; default: estimated (eq. O1).
    trust : Trust, None or 'calibrated'
        How far the observation is trusted (eq. O2); 'calibrated' (default): the trust
        :func:`calibrate_observation` stored in the model (``summary['observation_trust']``),
        or :data:`DEFAULT_TRUST` if it was never calibrated; None: no conditioning (phase and
        modes only).
    ended : TPProMP, optional
        :func:`modes_ended` of the model in this scene, if already made: it depends on the
        scene alone, so a caller observing one motion in one scene makes it once (the node,
        per followed motion), not per update.

    Returns
    -------
    Observation
        The conditioned model, the phase of the last sample, the duration, the log-likelihood
        and the mode weights.

    """
    t, y = _checked(model, times, states)
    trust = checked_trust(trust)
    if not isinstance(object_poses, Mapping):
        raise FrameError('observe: object poses: expected a dict object name -> RigidTransform, '
                         f'got {type(object_poses).__name__}')
    object_poses = dict(object_poses)  # the log-likelihood, if read later, reads this scene
    if ended is not None and not (
            isinstance(ended, type(model)) and ended.frames == model.frames
            and ended.dim == model.dim and ended.basis == model.basis
            and ended.n_components == model.n_components):
        raise TPProMPError('observe: ended must be modes_ended(model, object_poses): a model of '
                           'its frames, state dimension, basis and components, got '
                           f'{ended!r:.100}')
    stored = model.summary.get(TRUST_KEY, {})
    by_latest = stored.get('mode_evidence', MODE_EVIDENCE[0]) == 'latest'
    rate = stored.get('duration_rate', 1.0) if duration is None else 0.0  # a given one: rate moot
    if rate > 0 or not (by_latest or model.n_components == 1):
        grid, log_prior, loglik, latest = duration_terms(model, object_poses, t, y, duration)
        T, weights, total = duration_estimate(model, grid, log_prior, loglik)
        log_likelihood = partial(float, total)
    else:
        # the prior's median duration (or the given one) and one mode or the latest sample's
        # weights: only log p(y) reads the joint density of all the samples, computed if read
        grid, log_prior = candidate_durations(model, t[-1], duration)
        latest = latest_log_likelihood(model, object_poses, t[-1] / grid, y)
        T, by_latest = median_duration(grid, log_prior), True
        log_likelihood = partial(observed_log_likelihood, model, object_poses, t, y, duration)
    if by_latest:
        weights = np.exp(latest_mode_log_weights(model, log_prior, latest))
    phases = np.minimum(t / T, 1.0)
    if isinstance(trust, str):
        trust = calibrated_trust(model, phases[-1])
    if ended is None:
        ended = modes_ended(model, object_poses)
    conditioned = conditioned_on(ended, object_poses, phases, y, trust, T, weights)
    return Observation(conditioned, float(phases[-1]), T, weights, phases, trust,
                       log_likelihood)


def modes_ended(model: TPProMP, object_poses: Mapping[str, RigidTransform]) -> TPProMP:
    """Return the model with its modes' ends as calibrated (eq. O4): :func:`static_end` or own."""
    if model.summary.get(TRUST_KEY, {}).get('mode_end') == 'static':
        return static_end(model, object_poses)
    return model


def observed_log_likelihood(
    model: TPProMP, object_poses: Mapping[str, RigidTransform], times: np.ndarray,
    states: np.ndarray, duration: float | None = None,
) -> float:
    """Return log p(y) (eq. O1), durations and modes integrated out; arguments as observe's."""
    terms = duration_terms(model, object_poses, times, states, duration)
    return duration_estimate(model, *terms[:3])[2]


def candidate_durations(
    model: TPProMP, t_last: float, duration: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Return :func:`duration_grid`, or a given duration (checked) as the only candidate."""
    if duration is None:
        return duration_grid(model, t_last)
    given = real_number(duration)
    if given is None or not (0 < given <= MAX_DURATION_S and given >= t_last):
        raise TPProMPError(
            f'observe: duration must be a number of seconds in (0, {MAX_DURATION_S:g}] and at '
            f'least the last time {t_last:.6g} s, got {duration!r}'
        )
    return np.array([given]), np.zeros(1)


def duration_terms(
    model: TPProMP, object_poses: Mapping[str, RigidTransform], times: np.ndarray,
    states: np.ndarray, duration: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the durations (G,), their log prior (G,) and log-likelihoods (C, G) (eq. O1, O4).

    The log-likelihoods of all the samples (eq. O1), then of the latest one alone (eq. O4).
    Arguments as :func:`observe`, checked; a given duration is the only candidate.  The
    likelihood is computed once per distinct duration.
    """
    grid, log_prior = candidate_durations(model, times[-1], duration)
    distinct, index = np.unique(grid, return_inverse=True)
    phases = times[None, :] / distinct[:, None]
    if latest_by_state(model, states):  # not the position's latest density: it is not read
        loglik = cast(np.ndarray, fused_log_likelihood(  # latest=False: the array alone
            model, object_poses, phases, states[:, :3]))
        latest = latest_state_log_likelihood(model, object_poses, phases[:, -1], states[-1])
    else:  # the latest sample's from the same bordered matrices
        loglik, latest = fused_log_likelihood(model, object_poses, phases, states[:, :3],
                                              latest=True)
    return grid, log_prior, loglik[:, index], latest[:, index]


def duration_estimate(
    model: TPProMP, grid: np.ndarray, log_prior: np.ndarray, loglik: np.ndarray,
    rate: float | None = None,
) -> tuple[float, np.ndarray, float]:
    """
    Return the duration (s), the mode weights (C,) and log p(y) from :func:`duration_terms`.

    The duration is the median of p(T) p(y | T)^rate over the grid (eq. O1; rate 1: the
    posterior, 0: the prior's median; default the calibrated rate, 1 if never calibrated): a
    generalised posterior whose learning rate is chosen on held-out demos (SafeBayes, Grunwald
    2012), since a covariance learned from a few demos is overconfident about the motion's
    shape; the median, as it minimises the expected absolute phase error (module docstring).
    The mode weights are p(c | y) = sum_T p(c, T | y), the durations integrated out with
    their prior; log p(y) integrates the durations and modes.
    """
    if rate is None:
        rate = model.summary.get(TRUST_KEY, {}).get('duration_rate', 1.0)
    log_joint = joint_log_mass(model, log_prior, loglik)
    total = logsumexp(log_joint)  # log p(y)
    mixed = logsumexp(log_joint, axis=0) - log_prior  # log p(y | T), (G,)
    return (median_duration(grid, log_prior + rate * mixed),  # eq. O1
            np.exp(mode_log_weights(log_joint)), float(total))


def joint_log_mass(model: TPProMP, log_prior: np.ndarray, loglik: np.ndarray) -> np.ndarray:
    """Return log p(c) p(T) p(y | c, T) (C, G) from log p(T) (G,) and log p(y | c, T) (C, G)."""
    return np.log(np.maximum(model.mixture_weights, 1e-300))[:, None] + log_prior + loglik


def mode_log_weights(log_joint: np.ndarray) -> np.ndarray:
    """Return log p(c | y) (C,) from log p(c, T, y) (C, G), the durations summed out (eq. O4)."""
    return np.asarray(logsumexp(log_joint, axis=1)) - logsumexp(log_joint)


def latest_mode_log_weights(
    model: TPProMP, log_prior: np.ndarray, latest: np.ndarray
) -> np.ndarray:
    """
    Return log p(c | y_n) (C,), the mode weights of the latest sample alone (eq. O4).

    From :func:`duration_terms`' log prior (G,) and latest sample's log-likelihoods (C, G).
    """
    return mode_log_weights(joint_log_mass(model, log_prior, latest))  # eq. O4


def nearest_mode(
    model: TPProMP, object_poses: Mapping[str, RigidTransform], phases: np.ndarray,
    truth: np.ndarray,
) -> int:
    """
    Return the index of the component whose static prediction is nearest the truth.

    Nearest: the lowest mean distance over ``phases`` (T,), truth (T, 3) or (T, 7) at them, in
    the space the mixture grouped its demos in (positions, m, and for a 7-D model and truth the
    quaternion entries, each in the hemisphere of the mode's; ``mixture._trajectory_features``),
    so that a motion is the mode its demo would have been grouped with.  By position alone,
    modes that differ in how the gripper turns are told apart by chance: of 60 realistic
    pouring test recordings (``bench_online.py``'s splits, seeds 0 - 59) the nearest by state
    was the component of the recording's own pour in all 60, by position in 58.
    """
    modes = model.predict_modes(object_poses, phases)
    order = np.argsort(-model.mixture_weights, kind='stable')  # predict_modes' order
    full = model.dim == 7 and truth.shape[1] == 7
    errors = []
    for m in modes:
        distance = position_distance(m.mean[:, :3], truth[:, :3])
        if full:  # q and -q are one orientation: quaternion_distance takes the nearer sign
            distance = np.hypot(distance, quaternion_distance(m.mean[:, 3:], truth[:, 3:]))
        errors.append(distance.mean())
    return int(order[int(np.argmin(errors))])


def median_duration(grid: np.ndarray, log_mass: np.ndarray) -> float:
    """
    Return the median of a posterior over candidate durations (eq. O1), between them.

    Each duration stands for the cell of log T around it (the grid is even in log T): the
    cumulative mass is taken halfway through each one's own (the midpoint rule) and linear in
    log T between them, so the median is not rounded to a grid duration, whose steps would
    round the phase t_n / T with them.

    Parameters
    ----------
    grid : array, shape (G,)
        The durations, s, non-decreasing (:func:`duration_grid`).
    log_mass : array, shape (G,)
        Their unnormalised log posterior mass.

    Returns
    -------
    float
        The duration (s) at which the cumulative mass reaches half the total, within the
        grid's span.

    """
    mass = np.exp(log_mass - np.max(log_mass))  # shifted: no overflow
    midpoints = (np.cumsum(mass) - 0.5 * mass) / mass.sum()
    j = int(np.searchsorted(midpoints, 0.5))  # the first at or past half: one exists
    if j == 0:
        return float(grid[0])
    f = (0.5 - midpoints[j - 1]) / (midpoints[j] - midpoints[j - 1])
    return float(grid[j] * (grid[j - 1] / grid[j]) ** (1.0 - f))  # f = 1: grid[j] exactly


def calibrated_trust(model: TPProMP, phase: float) -> Trust | None:
    """
    Return the trust :func:`calibrate_observation` chose at the fraction nearest ``phase``.

    :data:`DEFAULT_TRUST` for a model never calibrated; all the samples for one calibrated
    before the sample count was chosen (no ``samples`` stored).
    """
    stored = model.summary.get(TRUST_KEY)
    if stored is None:
        return DEFAULT_TRUST
    return stored_trust(
        stored['trust'][int(np.argmin(np.abs(np.array(stored['fractions']) - phase)))])


def stored_trust(entry: Mapping[str, Any] | None) -> Trust | None:
    """Return the Trust of one entry of a stored ``trust`` list (None: no conditioning)."""
    return None if entry is None else Trust(entry['scale'], entry['keep_end'],
                                            entry.get('samples'))


def summary_problem(summary: Mapping[str, Any]) -> str | None:
    """
    Return what keeps :func:`observe` from reading a model's ``summary``, or None.

    What it reads, each optional (falsy: none, as observe takes it): ``durations_s``, the
    training durations of eq. O1's prior (a list of durations in [MIN_DURATION_S,
    MAX_DURATION_S] s), ``sample_period_s`` (a finite number > 0) and the observation trust
    (:func:`stored_trust_problem`).  The text starts with the field.
    """
    durations = summary.get('durations_s')
    if durations and not (isinstance(durations, list) and all(
            (v := real_number(d)) is not None and MIN_DURATION_S <= v <= MAX_DURATION_S
            for d in durations)):
        return (f'durations_s: expected a list of durations in [{MIN_DURATION_S}, '
                f'{MAX_DURATION_S}] s, got {durations!r:.200}')
    period = summary.get('sample_period_s')
    if period and not ((v := real_number(period)) is not None and 0 < v < math.inf):
        return f'sample_period_s: expected a finite number > 0 (s), got {period!r:.200}'
    return stored_trust_problem(summary[TRUST_KEY]) if TRUST_KEY in summary else None


def stored_trust_problem(stored: Any) -> str | None:
    """
    Return what keeps ``stored`` from being a model's ``summary[TRUST_KEY]``, or None.

    What :func:`observe` reads of :func:`calibrate_observation`'s table: an object whose
    ``fractions`` (each :func:`is_fraction`) and ``trust`` (each None or an object
    :func:`stored_trust` makes a Trust of) are lists of one length >= 1, and, if there (a model
    calibrated before they were chosen has them not), ``duration_rate`` (:func:`is_rate`),
    ``mode_evidence`` (one of :data:`MODE_EVIDENCE`) and ``mode_end`` (:data:`MODE_ENDS`).
    The text starts with the field, e.g. 'observation_trust.fractions: expected ...'.
    """
    if not isinstance(stored, dict):
        return f'{TRUST_KEY}: expected an object, got {type(stored).__name__}'
    problem = _trust_table_problem(stored)
    return problem and f'{TRUST_KEY}.{problem}'


def _trust_table_problem(stored: dict[str, Any]) -> str | None:
    """Return :func:`stored_trust_problem` of an object, the field named from within it."""
    fractions, trust = stored.get('fractions'), stored.get('trust')
    if not (isinstance(fractions, list) and fractions and all(map(is_fraction, fractions))):
        return f'fractions: expected a non-empty list of numbers in (0, 1), got {fractions!r:.200}'
    if not (isinstance(trust, list) and len(trust) == len(fractions)):
        return (f'trust: expected a list of {len(fractions)} entries, one per fraction, got '
                f'{trust!r:.200}')
    for i, entry in enumerate(trust):
        expected = f'trust[{i}]: expected null or an object of scale, keep_end and samples'
        if not (entry is None or isinstance(entry, dict)):
            return f'{expected}, got {entry!r:.200}'
        try:
            stored_trust(entry)
        except (TPProMPError, KeyError) as e:  # KeyError: a field missing
            return f'{expected} ({type(e).__name__}: {e})'
    if not is_rate(stored.get('duration_rate', 0.0)):
        return f"duration_rate: expected a number in [0, 1], got {stored['duration_rate']!r:.200}"
    for key, allowed in (('mode_evidence', MODE_EVIDENCE), ('mode_end', MODE_ENDS)):
        if stored.get(key, allowed[0]) not in allowed:
            return f'{key}: expected one of {list(allowed)}, got {stored[key]!r:.200}'
    return None


def end_kept(promp: ProMP, plain: ViaPointUpdate) -> ViaPointUpdate:
    """
    Return a :meth:`.ProMP.via_point_update` confined to the directions the end does not see.

    With the plain update's mean mu_w + Sigma_w H^T S^-1 r and rows Y = L^-1 H Sigma_w
    (S = L L^T), the end-keeping one is mu_w + P (Sigma_w H^T S^-1 r) and Y P^T, with
    P = I - Sigma_w H_e^T (H_e Sigma_w H_e^T)^-1 H_e (eq. O2); the evidence is the same.

    Parameters
    ----------
    promp : ProMP
        The ProMP conditioned, p = M K weights.
    plain : ViaPointUpdate
        Its plain update: mean (p,), rows (n, p).

    Returns
    -------
    ViaPointUpdate
        The end-keeping update: mean (p,), rows (n, p), the plain evidence.

    """
    M, K = promp.n_dims, promp.basis.n_features
    # P^T = I - H_e^T (H_e Sigma_w H_e^T)^-1 H_e Sigma_w; H_e^T x spreads x_m over psi
    psi, gain = promp.end_gain  # (K,), (M, p): once per mode, not per observed update

    def keep_end(v: np.ndarray) -> np.ndarray:  # v P^T for rows v (n, p)
        return v - (v.reshape(len(v), M, K) @ psi) @ gain

    return ViaPointUpdate(
        promp.mean + keep_end((plain.mean - promp.mean)[None])[0],
        keep_end(plain.rows),
        plain.log_evidence,
    )


def static_end(model: TPProMP, object_poses: Mapping[str, RigidTransform]) -> TPProMP:
    """
    Return the model with every mode's end position moved to the static prediction's (eq. O4).

    The mode the observation recognises keeps its path and takes the goal the scene predicts
    statically (the most probable mode's, e*): a mode's end is learned from its 2 - 4 demos
    alone, partly by chance, while both pours end at the goal the object frames give.  Mode c's
    fused world end e_c (eq. 9) is shifted in every frame r by the same world displacement,
    d_r = A_r^T (e* - e_c) in its local positions, with the smallest change of the RBF
    weights: mu_w,r += d_r kron v / (psi(1)^T v), v = psi(1) with its polynomial entries
    zeroed (those would move the whole path), so the path moves only within the last basis
    widths.  The frames' gains at the end sum to I (eq. 9) and the covariances stay, so the
    fused end moves by e* - e_c exactly; the quaternions stay each mode's own (the pours'
    ends differ in orientation).  The static prediction itself is unchanged; one mode is
    returned as it is.
    """
    if model.n_components == 1:
        return model
    order = np.argsort(-model.mixture_weights, kind='stable')  # predict_modes' order
    modes = model.predict_modes(object_poses, np.ones(1))
    ends = {int(c): mode.mean[0, :3] for c, mode in zip(order, modes)}  # e_c
    maps = model.state_maps(object_poses)[0][:, :3, :3]
    basis, R, D = model.basis, model.n_frames, model.dim
    psi = basis(np.ones(1))[0]
    v = np.where(np.arange(len(psi)) < basis.n_rbf, psi, 0.0) if basis.n_rbf else psi
    components = list(model.components)
    for c, promp in enumerate(components):
        if c != model.best_component:  # the static prediction's own end: no shift
            shift = np.zeros((R, D))
            shift[:, :3] = (ends[model.best_component] - ends[c]) @ maps  # A_r^T (e* - e_c), O4
            mean = promp.mean + np.outer(shift.reshape(-1), v / (psi @ v)).reshape(-1)
            components[c] = ProMP(promp.basis, mean, promp.cov, promp.noise_var, promp.summary)
    return model.replaced(components)


def conditioned_on(
    model: TPProMP, object_poses: Mapping[str, RigidTransform], phases: np.ndarray,
    states: np.ndarray, trust: Trust | None, duration: float, weights: np.ndarray,
) -> TPProMP:
    """
    Return the model conditioned on the observed states at their phases (eq. O2).

    On the latest ``trust.samples`` of them (None: all), covariance s R sigma^2 per frame
    (:func:`observation_noise`), plainly or keeping the end (:func:`end_kept`); trust None:
    not conditioned.  The result has the mixture weights ``weights``, the duration
    ``duration`` and in ``summary['observed']`` the number of samples conditioned on.
    """
    updates = observation_updates(model, object_poses, phases, states, trust)
    components = (model.components if updates is None
                  else tuple(c.updated(u) for c, u in zip(model.components, updates)))
    conditioned = 0 if trust is None else len(states[trust.latest])
    return model.replaced(components, weights, duration,
                          {**model.summary, 'observed': conditioned})


def observation_updates(
    model: TPProMP, object_poses: Mapping[str, RigidTransform], phases: np.ndarray,
    states: np.ndarray, trust: Trust | None,
) -> list[ViaPointUpdate] | None:
    """
    Return each component's update of :func:`conditioned_on` (eq. O2), None if not conditioned.

    What a prediction at fixed phases needs of it (:meth:`.PredictionPlan.updated`, the
    calibration's: no (p, p) covariance is formed); arguments as :func:`conditioned_on`'s.
    """
    if trust is None:
        return None
    std, q_std = observation_noise(model, trust.scale)
    # every sample a via-point of that std, as arrays: no ViaPoint object and checks each
    variances = [std**2] * 3 + [q_std**2] * (model.dim - 3)
    covs = np.broadcast_to(np.diag(variances), (len(phases[trust.latest]), model.dim, model.dim))
    states, masks = states[trust.latest], None
    if states.shape[1] < model.dim:  # positions alone of a 7-D model: those conditioned on
        states = np.hstack([states, np.tile([0.0, 0.0, 0.0, 1.0], (len(states), 1))])
        masks = np.broadcast_to(np.arange(model.dim) < 3, states.shape)
    updates, _ = model.state_updates(object_poses, phases[trust.latest], states, covs, masks)
    if trust.keep_end:
        updates = [end_kept(c, u) for c, u in zip(model.components, updates)]
    return updates


def observed_part(demo: Demo, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Return the times (s from its start) and states of a demo's samples at phase <= fraction."""
    keep = demo.phase <= fraction + 1e-12
    return demo.times[keep] - demo.times[0], demo.states[keep]


def errors_after(
    mean: np.ndarray, truth: np.ndarray, fraction: float, phases: np.ndarray = ERROR_PHASES
) -> tuple[float, float]:
    """
    Return the mean position error after the observed fraction and the end error, m.

    mean, truth: (T, D) at ``phases`` (T,), the last one 1.
    """
    distance = np.linalg.norm(mean[:, :3] - truth[:, :3], axis=1)
    return float(distance[phases > fraction].mean()), float(distance[-1])


def keeps_end(end: np.ndarray, margin: float = MARGIN) -> np.ndarray:
    """
    Return which candidates keep the end at every fraction (eq. O3).

    Kept at a fraction: mean error + ``margin`` paired SE <= the static one's.  At every
    fraction: the plain update at a trust moves the goal through the same learned
    correlations whatever was observed, so an end kept at one fraction and made worse at
    another says those correlations are chance.

    Parameters
    ----------
    end : array, shape (F, N, J + 1)
        Held-out end errors of J candidates and, last, of the static prediction, on N demos,
        per observed fraction.
    margin : float
        Paired standard errors.

    Returns
    -------
    array of bool, shape (J,)
        At every fraction mean(end_j) + margin se_j <= mean(end_static) (to
        :data:`END_TOLERANCE`), se_j = sd(end_j - end_static) / sqrt(N): an end the held-out
        demos cannot tell from a worse one is not kept.

    """
    diff = end[..., :-1] - end[..., -1:]  # (F, N, J)
    se = diff.std(axis=1, ddof=1) / math.sqrt(end.shape[1])
    return np.all(diff.mean(axis=1) + margin * se <= END_TOLERANCE, axis=0)


def plain_keeps_end(candidates: Sequence[Trust | None], kept: np.ndarray) -> np.ndarray:
    """
    Return ``kept`` with a plain update kept only if every plain one of its scale is (eq. O3).

    The plain update at a trust s moves the goal through the same learned start -> end
    correlations whichever samples it conditions on: an end the last sample keeps and all
    the samples make worse says those correlations are chance.

    Parameters
    ----------
    candidates : sequence of Trust or None
        The J candidates (None: no conditioning).
    kept : array of bool, shape (J,)
        Which keep the end (:func:`keeps_end`).

    Returns
    -------
    array of bool, shape (J,)

    """
    plain = np.array([c is not None and not c.keep_end for c in candidates])
    scales = np.array([np.nan if c is None else c.scale for c in candidates])
    return kept & ~(plain & np.isin(scales, scales[plain & ~kept]))


def simplest_within_margin(rest: np.ndarray, allowed: np.ndarray, margin: float = MARGIN) -> int:
    """
    Return the simplest candidate within ``margin`` paired standard errors of the best (eq. O3).

    Parameters
    ----------
    rest : array, shape (N, J)
        Held-out errors of J candidates, simplest first, on N demos (or cases): the
        rest-of-motion errors of the trusts (eq. O3), the phase errors of the duration's
        learning rates (eq. O1).
    allowed : array of bool, shape (J,)
        The candidates that may be chosen, e.g. those that keep the end (the best is taken
        among these).
    margin : float
        Paired standard errors.

    Returns
    -------
    int
        The first allowed candidate j with mean(rest_j) <= mean(rest_best) + margin se_j,
        se_j = sd(rest_j - rest_best) / sqrt(N); 0 when none is allowed.

    """
    means = np.where(allowed, rest.mean(axis=0), np.inf)
    if not np.isfinite(means).any():
        return 0
    best = int(np.argmin(means))
    se = (rest - rest[:, best:best + 1]).std(axis=0, ddof=1) / math.sqrt(len(rest))
    return int(np.flatnonzero(allowed & (means <= means[best] + margin * se))[0])


def calibrate_observation(
    model: TPProMP,
    demos: Sequence[Demo],
    fit: Callable[[list[Demo]], TPProMP] | None = None,
    scales: Sequence[float] = TRUST_SCALES,
    fractions: Sequence[float] = CALIBRATION_FRACTIONS,
    rates: Sequence[float] = DURATION_RATES,
    sample_counts: Sequence[int | None] = SAMPLE_COUNTS,
    max_held_out: int = MAX_HELD_OUT,
) -> TPProMP:
    """
    Return the model with the trust of eq. O2 chosen on its training demos (eq. O3).

    Leave-one-demo-out: a model fit on all demos but one (``fit``, default :meth:`TPProMP.fit`
    with this model's basis, frame set, components and up axis) observes the first
    ``fractions`` of the held-out demo, duration unknown; of more than ``max_held_out`` demos,
    that many evenly spread are held out.  First the duration's learning rate
    (eq. O1) is chosen by the phase errors (:func:`simplest_within_margin`), and for a mixture
    the mode evidence (eq. O4) by the mode log loss and the modes' end (:data:`MODE_ENDS`) by
    the end errors of the re-weighted modes; with them, the model is conditioned with
    every :class:`Trust` of ``sample_counts`` x ``scales`` x (end kept, plain), and not at
    all, and the rest-of-motion and end errors of each, and of the static prediction, are
    taken per demo and fraction.  Kept, for every fraction: :func:`simplest_within_margin` of
    the rest errors of all the cases, among the candidates that keep the end
    (:func:`keeps_end`) at every fraction, plain ones only if every plain one of their scale
    does (:func:`plain_keeps_end`).

    Parameters
    ----------
    model : TPProMP
        The model fit on ``demos``.
    demos : sequence of Demo
        Its training demos (3 or more).
    fit : callable, optional
        demos -> TPProMP, how the model was fit.
    scales : sequence of float
        Candidate trust scales s.
    fractions : sequence of float
        Observed fractions of each held-out demo.
    rates : sequence of float
        Candidate learning rates of the duration's posterior (eq. O1), simplest first; kept:
        :func:`simplest_within_margin` of the phase errors of the held-out demos' last
        observed samples.
    sample_counts : sequence of int or None
        Candidate numbers of the latest samples conditioned on (None: all), simplest first.
    max_held_out : int
        Most demos held out (:data:`MAX_HELD_OUT`), each by a fit on all the others.

    Returns
    -------
    TPProMP
        A copy of the model whose ``summary['observation_trust']`` holds the choice per
        fraction, the same for all (``scale``, None: no conditioning, ``keep_end`` and
        ``samples``; ``duration_rate``; ``mode_evidence``, one of :data:`MODE_EVIDENCE`;
        ``mode_end``, one of :data:`MODE_ENDS`, 'own' for one component), the table: the
        candidates' labels and their mean rest and end errors (m), per fraction, the static
        last, and the mean mode log loss of each mode evidence (nats), and the ``seconds``
        the calibration took (not written to a model file: ``model_file.TIMING_KEYS``).

    """
    began = time.perf_counter()
    demos = list(demos)
    if len(demos) < 3:
        raise TPProMPError(f'calibrate_observation: needs 3 or more demos, got {len(demos)}')
    for what, values, rule, valid in (
            ('scales', scales, 'finite numbers > 0',
             lambda s: (v := real_number(s)) is not None and 0 < v < math.inf),
            ('fractions', fractions, 'numbers in (0, 1)', is_fraction),
            ('rates', rates, 'numbers in [0, 1]', is_rate),
            ('sample_counts', sample_counts, 'None (all) or ints >= 1',
             lambda k: k is None or (is_integer(k) and k >= 1))):
        if not len(values) or not all(valid(v) for v in values):
            raise TPProMPError(f'calibrate_observation: {what} must be a non-empty sequence '
                               f'of {rule}, got {list(values)!r}')
    if not (is_integer(max_held_out) and max_held_out >= 2):
        raise TPProMPError('calibrate_observation: max_held_out must be an int >= 2 (the '
                           f'paired standard errors need two demos), got {max_held_out!r}')
    if fit is None:
        def fit(train: list[Demo]) -> TPProMP:
            return type(model).fit(train, model.basis, n_components=model.n_components,
                                   frames=model.frame_set, up=model.up)
    # simplest first: no conditioning, then fewer samples, less trust before more, the end
    # kept before not
    candidates = [None, *(Trust(float(s), keep, k) for k in sample_counts
                          for s in sorted(scales, reverse=True) for keep in (True, False))]
    # per held-out demo and fraction: (fold, demo, truth, static, t, y, estimates, the log
    # mode weights of each MODE_EVIDENCE (E, C), the demo's nearest mode)
    cases = []
    # at most max_held_out demos held out, evenly spread: their fits and cases bound the cost
    held = np.round(np.linspace(0, len(demos) - 1, min(len(demos), max_held_out))).astype(int)
    for k in held:
        held_out = demos[k]
        try:
            fold = fit(demos[:k] + demos[k + 1:])
        except TPProMPError as e:
            raise TPProMPError(f'calibrate_observation: the fit without demo {k} '
                               f'({held_out.name!r}) failed: {e}') from None
        truth = states_at(held_out, ERROR_PHASES)
        static = fold.predict(held_out.frames, ERROR_PHASES)[0]
        nearest = nearest_mode(fold, held_out.frames, ERROR_PHASES, truth)
        for fraction in fractions:
            t, y = _checked(fold, *observed_part(held_out, fraction))
            grid, log_prior, loglik, latest = duration_terms(fold, held_out.frames, t, y)
            estimates = [duration_estimate(fold, grid, log_prior, loglik, rate) for rate in rates]
            modes = np.array([mode_log_weights(joint_log_mass(fold, log_prior, loglik)),
                              latest_mode_log_weights(fold, log_prior, latest)])
            cases.append((fold, held_out, truth, static, t, y, estimates, modes, nearest))
    # the duration's learning rate: the simplest within the margin of the lowest mean phase
    # error of the held-out demos (rates simplest first)
    phase_errors = np.array([[abs(min(t[-1] / e[0], 1.0) - t[-1] / demo.duration)
                              for e in estimates]
                             for _, demo, _, _, t, _, estimates, _, _ in cases])
    v = simplest_within_margin(phase_errors, np.ones(len(rates), dtype=bool))
    # the mode evidence (eq. O4): the simplest within the margin of the lowest mean held-out
    # mode log loss, -log p(nearest mode | y); one mode: nothing to recognise
    mode_loss = np.array([-modes[:, nearest] for *_, modes, nearest in cases])
    evidence = (simplest_within_margin(mode_loss, np.ones(len(MODE_EVIDENCE), dtype=bool))
                if model.n_components > 1 else 0)
    # per case the phases and the mode weights, as observe has them
    seen_as = [(np.minimum(t / estimates[v][0], 1.0), np.exp(modes[evidence]))
               for *_, t, _, estimates, modes, _ in cases]
    # each fold's plan at the error phases with either end of its modes (eq. O4; one mode:
    # its own), made once for the end errors and every candidate of its held-out demo's cases:
    # what conditioned_on(...).predict(...) gives, without the (p, p) covariances
    ends = MODE_ENDS if model.n_components > 1 else MODE_ENDS[1:]
    plans = [{end: (static_end(fold, held_out.frames) if end == 'static' else fold).at_phases(
        ERROR_PHASES) for end in ends} for fold, held_out, *_ in cases[::len(fractions)]]
    # the modes' end: the static end unless each mode's own beats it on the held-out demos by
    # MODE_END_MARGIN, the re-weighted modes not conditioned
    mode_end = MODE_ENDS[1]
    if model.n_components > 1:
        end_errors = np.array([[errors_after(plans[i // len(fractions)][end].updated(
            None, weights).predict(held_out.frames)[0], truth, 0.0)[1] for end in MODE_ENDS]
            for i, ((_, held_out, truth, *_), (_, weights)) in enumerate(zip(cases, seen_as))])
        mode_end = MODE_ENDS[simplest_within_margin(end_errors, np.ones(len(MODE_ENDS), bool),
                                                    MODE_END_MARGIN)]
    # errors[k * F + f, j, 0 / 1]: rest / end error of candidate j (the last: static)
    errors = np.zeros((len(cases), len(candidates) + 1, 2))
    for i, ((_, held_out, truth, static, _, y, *_), (phases, weights)) in enumerate(
            zip(cases, seen_as)):
        fraction, plan = fractions[i % len(fractions)], plans[i // len(fractions)][mode_end]
        for j, trust in enumerate(candidates):
            updates = observation_updates(plan.model, held_out.frames, phases, y, trust)
            errors[i, j] = errors_after(plan.updated(updates, weights).predict(
                held_out.frames)[0], truth, fraction)
        errors[i, -1] = errors_after(static, truth, fraction)
    mean = errors.reshape(len(held), len(fractions), -1, 2).mean(axis=0)  # (F, J + 1, 2)
    end = errors.reshape(len(held), len(fractions), -1, 2)[..., 1].transpose(1, 0, 2)
    allowed = plain_keeps_end(candidates, keeps_end(end))  # at every fraction (eq. O3)
    # one choice on the cases of every fraction, (demo, fraction) pairs: 3x the evidence
    chosen = candidates[simplest_within_margin(errors[:, :-1, 0], allowed)]
    table: dict[str, Any] = {
        'trust': [None if chosen is None else
                  {'scale': chosen.scale, 'keep_end': chosen.keep_end, 'samples': chosen.samples}
                  ] * len(fractions),
        'duration_rate': float(rates[v]),
        'mode_evidence': MODE_EVIDENCE[evidence],
        'mode_end': mode_end,
        'mode_log_loss': mode_loss.mean(axis=0).tolist(),
        'fractions': list(fractions),
        'candidates': ['none', *(c.label() for c in candidates[1:] if c), 'static'],
        'rest_m': mean[..., 0].tolist(),
        'end_m': mean[..., 1].tolist(),
        'phase_error': phase_errors.mean(axis=0).tolist(),
        'seconds': time.perf_counter() - began,
    }
    return model.replaced(summary={**model.summary, TRUST_KEY: table})
