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
Probabilistic Movement Primitive: a Gaussian over basis-function weights.

Model (Paraschos et al. 2013), for a trajectory y_t in R^M at phase z_t:

    y_t = Phi_t w + eps,   Phi_t = I_M kron psi(z_t)^T,   eps ~ N(0, Sigma_eps = diag(noise_var))
    w ~ N(mean, cov)

so the marginal at a phase is N(Phi_t mean, Phi_t cov Phi_t^T + Sigma_eps).

Learning (Gomez-Gonzalez et al., T-RO 2017): EM with a MAP prior.  Each
demo's weights w_n are latent; the E-step computes their Gaussian posterior
N(m_n, S_n), the M-step the MAP update of mean, cov and noise_var under a
Normal-Inverse-Wishart prior on (mean, cov) with k0 = 0 (flat on the mean),
v0 = dim(w) + 1 and scale S0 = (v0 + dim(w) + 1) Sigma0, so the prior's mode is
Sigma0 = block-diagonal (per trajectory dimension) of the least-squares
estimate's covariance, plus a small jitter.  With few demos and many weights
this keeps cov well conditioned.  The mean is updated by exact maximisation
given cov and noise (ECME, Liu & Rubin 1994) rather than EM's partial step,
which creeps for hundreds of iterations on short demos.  No iteration can
decrease the objective sum_n log p(y_n | theta) + log p(theta), which is
recorded per iteration.  Each distinct posterior precision is inverted once: by one Cholesky
factor (LAPACK potrf, then potri), or by halves on a few hundred weights (the 2 x 2 block inverse,
mostly matrix products); after block-diagonal posteriors (S0 is block diagonal) the covariance is
blocks plus rank N: the next E-step goes by Woodbury (:func:`.spd.low_rank_posteriors`).

Weights are laid out dimension-major: w[m * K + k] is weight k of dimension m.
"""

from __future__ import annotations

from contextlib import contextmanager
from functools import cached_property, lru_cache
import math
from typing import Any, Iterator, NamedTuple, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg.blas import dtrmm
from scipy.linalg.lapack import dpotrf, dtrtri

from .basis import Basis
from .demos import check_phases, real_number
from .errors import CovarianceError, TPProMPError
from .spd import cholesky, low_rank_pays, low_rank_posteriors, spd_inverse_by_halves

LOG_2PI = np.log(2.0 * np.pi)
#: Phases at which EM compares successive predictions to decide convergence.
CHECK_PHASES = np.linspace(0.0, 1.0, 101)
#: Eigenvalues of sum_n G_n below this fraction of the largest span weight directions no phase
#: reaches.
NULL_RTOL = 1e-10
#: With no spread in the demos the prior's variance floor is this fraction of the mean squared
#: weight (times prior_jitter): a relative std of 1e-7, far below any demo's spread.
FLAT_RTOL = 1e-10


def as_trajectories(
    trajectories: Sequence[tuple[ArrayLike, ArrayLike]],
) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for i, (z, y) in enumerate(trajectories):
        z = check_phases(z, f'trajectory {i} phases')
        y = np.asarray(y, dtype=float)
        if y.ndim != 2 or y.shape[0] != z.shape[0]:
            raise TPProMPError(
                f'trajectory {i}: values must be (T, M) with T = {z.shape[0]} phases, got'
                f' {y.shape}'
            )
        out.append((z, y))
    if out and len({y.shape[1] for _, y in out}) != 1:
        raise TPProMPError(
            f'trajectories differ in dimension: {sorted({y.shape[1] for _, y in out})}'
        )
    return out


class Statistics:
    """
    Per-demo sufficient statistics: G_n = sum_t psi psi^T, B_n = sum_t psi y^T, yy_n = sum_t y^2.

    Phi_n^T Sigma_eps^-1 Phi_n = diag(1 / noise_var) kron G_n, so one K x K
    matrix per demo replaces the (T M) x (M K) observation matrix.  Demos
    sampled at the same phases share G_n and hence, for given parameters, one
    posterior covariance: group[n] indexes the distinct G_n, first[g] is a
    demo of group g.
    """

    def __init__(
        self, basis: Basis, trajectories: Sequence[tuple[np.ndarray, np.ndarray]]
    ) -> None:
        psis = [basis(z) for z, _ in trajectories]
        self.G = np.stack([p.T @ p for p in psis])  # (N, K, K)
        self.B = np.stack([p.T @ y for p, (_, y) in zip(psis, trajectories)])  # (N, K, M)
        self.yy = np.stack([(y * y).sum(axis=0) for _, y in trajectories])  # (N, M)
        self.T = np.array([y.shape[0] for _, y in trajectories], dtype=float)  # (N,)
        self.basis = basis
        self._group()

    def _group(self) -> None:
        index: dict[bytes, int] = {}
        self.group = np.array(
            [index.setdefault(G.tobytes(), len(index)) for G in self.G], dtype=int
        )
        self.first = np.unique(self.group, return_index=True)[1]

    def subset(self, index: np.ndarray) -> Statistics:
        """Return the statistics of the demos at `index`."""
        sub = object.__new__(Statistics)
        sub.G, sub.B, sub.yy, sub.T = self.G[index], self.B[index], self.yy[index], self.T[index]
        sub.basis = self.basis
        sub._group()
        return sub

    def ridge_weights(self, ridge: float) -> np.ndarray:
        """Least-squares weights per demo, (N, M*K), with penalty ridge * T_n."""
        N, K, M = self.B.shape
        reg = (ridge * self.T)[:, None, None] * np.eye(K)
        W = np.linalg.solve(self.G + reg, self.B)  # (N, K, M)
        return W.transpose(0, 2, 1).reshape(N, M * K)

    def residual_var(self, weights: np.ndarray) -> np.ndarray:
        """Mean squared residual per dimension of weights (N, M*K), ignoring their uncertainty."""
        N, K, M = self.B.shape
        W = weights.reshape(N, M, K)
        sse = (
            self.yy
            - 2 * np.einsum('nmk,nkm->nm', W, self.B)
            + np.einsum('nmk,nkl,nml->nm', W, self.G, W)
        )
        return sse.sum(axis=0) / self.T.sum()


class _Posterior:
    """
    The E-step's result: q(w_n) = N(m[n], S[group[n]]) and log p(y_n | theta) per demo.

    S holds one covariance per distinct G_n, full (G, p, p) or per-dimension
    blocks (G, M, K, K); cov_inv and logdet_cov are those of the weight covariance.
    """

    def __init__(
        self,
        m: np.ndarray,
        S: np.ndarray,
        group: np.ndarray,
        loglik: np.ndarray,
        cov_inv: np.ndarray,
        logdet_cov: float,
    ) -> None:
        self.m, self.S, self.group, self.loglik = m, S, group, loglik
        self.cov_inv, self.logdet_cov = cov_inv, logdet_cov

    def group_sum(self, x: np.ndarray) -> np.ndarray:
        """X (N, ...) summed over each group of demos sharing S, (G, ...)."""
        out = np.zeros((len(self.S),) + x.shape[1:])
        np.add.at(out, self.group, x)
        return out

    def group_weights(self, weights: np.ndarray) -> np.ndarray:
        """Return the weights summed over each group of demos sharing S."""
        return self.group_sum(weights)

    def cov_sum(self, weights: np.ndarray) -> np.ndarray:
        """sum_n weights[n] S_n."""
        return np.tensordot(self.group_weights(weights), self.S, 1)

    def shift_mean(self, delta: np.ndarray) -> None:
        """Move the posterior means for the prior mean moved by delta: m_n += S_n cov^-1 delta."""
        if self.S.ndim == 4:
            M, K = self.S.shape[1:3]
            v = np.einsum('mkl,ml->mk', self.cov_inv, delta.reshape(M, K))
            shift = np.einsum('gmkl,ml->gmk', self.S, v).reshape(len(self.S), -1)
        else:
            shift = self.S @ (self.cov_inv @ delta)
        self.m = self.m + shift[self.group]


def posterior(
    stats: Statistics, mean: np.ndarray, cov: np.ndarray, noise_var: np.ndarray,
    low_rank: tuple[np.ndarray, np.ndarray] | None = None,
) -> _Posterior:
    """
    E-step: posterior N(m_n, S_n) of each demo's weights and log p(y_n | theta).

    As a :class:`_Posterior`.

    cov is the full (M K, M K) weight covariance, or its per-dimension blocks
    (M, K, K) when it is block diagonal (then every S_n is too).  Precision
    P_n = cov^-1 + diag(1/noise_var) kron G_n, inverted once per distinct
    G_n; the marginal likelihood uses Woodbury and the determinant lemma in
    weight space, so no (T M) x (T M) matrix is ever formed.  low_rank: (blocks (M, K, K),
    D (M K, r)) with full cov = blockdiag(blocks) + D D^T, for :func:`.spd.low_rank_posteriors`.
    """
    N, K, M = stats.B.shape
    p = M * K
    mu = mean.reshape(M, K)
    GR = stats.G[stats.first][:, None] / noise_var[None, :, None, None]  # Phi^T R^-1 Phi blocks
    e = ((stats.B / noise_var).transpose(0, 2, 1)
         - np.einsum('nkl,ml->nmk', stats.G, mu) / noise_var[:, None])  # Phi^T R^-1 (y - Phi mean)
    logdet_P = np.empty(len(stats.first))
    if cov.ndim == 3:
        L = cholesky(cov, 'weight covariance')
        logdet_cov = 2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum()
        cov_inv = np.linalg.solve(cov, np.broadcast_to(np.eye(K), cov.shape))
        P = cov_inv[None] + GR  # (G, M, K, K)
        logdet_P = 2.0 * np.log(np.diagonal(cholesky(P, 'posterior weight precision'),
                                            axis1=-2, axis2=-1)).sum(axis=(1, 2))
        S = np.linalg.inv(P)
        S = 0.5 * (S + np.swapaxes(S, -1, -2))
        Se = (S[stats.group] @ e[..., None])[..., 0]
        m = mean + Se.reshape(N, p)  # m_n = S_n (Bn + cov^-1 mean)
        eSe = np.einsum('nmk,nmk->n', e, Se)
    else:
        e = e.reshape(N, p)
        if low_rank is None:
            cov_inv, logdet_cov = spd_inverse_by_halves(cov, 'weight covariance')
            S = np.empty((len(stats.first), p, p))
            for g in range(len(S)):
                P = cov_inv.copy()
                P.reshape(M, K, M, K)[np.arange(M), :, np.arange(M), :] += GR[g]
                S[g], logdet_P[g] = spd_inverse_by_halves(P, 'posterior weight precision')
        else:  # block (K x K) factors and rank-r products only: p^2 r, not p^3 per precision
            cov_inv, logdet_cov, S, logdet_P = low_rank_posteriors(*low_rank, GR)
        Se = np.empty((N, p))
        for g in range(len(S)):
            Se[stats.group == g] = e[stats.group == g] @ S[g]
        m = mean + Se
        eSe = np.einsum('np,np->n', e, Se)
    # log N(y; Phi mean, Phi cov Phi^T + Sigma_eps) with r = y - Phi mean
    rr = (
        stats.yy
        - 2 * np.einsum('mk,nkm->nm', mu, stats.B)
        + np.einsum('mk,nkl,ml->nm', mu, stats.G, mu)
    ) / noise_var
    logdet = stats.T * np.log(noise_var).sum() + logdet_cov + logdet_P[stats.group]
    loglik = -0.5 * (rr.sum(axis=1) - eSe + logdet + stats.T * M * LOG_2PI)
    return _Posterior(m, S, stats.group, loglik, cov_inv, logdet_cov)


def _block_diagonal(blocks: np.ndarray) -> np.ndarray:
    """Return the (M K, M K) matrix with the per-dimension blocks (M, K, K) on its diagonal."""
    M, K, _ = blocks.shape
    full = np.zeros((M, K, M, K))
    full[np.arange(M), :, np.arange(M), :] = blocks
    return full.reshape(M * K, M * K)


def _dim_blocks(S: np.ndarray, M: int, K: int) -> np.ndarray:
    """
    Per-dimension diagonal blocks (G, M, K, K) of posterior covariances.

    Full or already blocked.
    """
    if S.ndim == 4:
        return S
    idx = np.arange(M)
    return np.moveaxis(S.reshape(len(S), M, K, M, K)[:, idx, :, idx, :], 0, 1)


def expected_sse(stats: Statistics, post: _Posterior) -> np.ndarray:
    """E[sum_t |y_nt - Phi_t w_n|^2] per demo and dimension, (N, M), under q(w_n) = N(m_n, S_n)."""
    N, K, M = stats.B.shape
    W = post.m.reshape(N, M, K)
    trace = np.einsum(
        'gkl,gmlk->gm', stats.G[stats.first], _dim_blocks(post.S, M, K)
    )  # tr(G_n S_n,mm)
    return (
        stats.yy
        - 2 * np.einsum('nmk,nkm->nm', W, stats.B)
        + np.einsum('nmk,nkl,nml->nm', W, stats.G, W)
        + trace[post.group]
    )


def check_regularisers(ridge: object, prior_jitter: object) -> None:
    """Raise TPProMPError unless ridge is a finite number >= 0 and prior_jitter one > 0."""
    for name, value, rule, valid in (('ridge', ridge, '>= 0', lambda v: v >= 0),
                                     ('prior_jitter', prior_jitter, '> 0', lambda v: v > 0)):
        if (v := real_number(value)) is None or not (math.isfinite(v) and valid(v)):
            raise TPProMPError(f'{name} must be a finite number {rule}, got {value!r}')


def niw_prior(
    W: np.ndarray,
    weights: ArrayLike,
    M: int,
    K: int,
    prior_jitter: float = 1e-4,
    prior_dof: float | None = None,
    jitter_floor: float | None = None,
) -> tuple[np.ndarray, float, np.ndarray]:
    """
    Normal-Inverse-Wishart prior (k0 = 0) on a weight covariance from point estimates W (N, M*K).

    Sigma0 = per-dimension K x K blocks of the (weighted) least-squares covariance
    plus prior_jitter * its mean variance (at least jitter_floor) on the diagonal;
    v0 = M K + 1 unless given; S0 = (v0 + M K + 1) Sigma0, so the prior's mode is Sigma0.
    Returns (S0, v0, Sigma0).
    """
    p = M * K
    w = np.asarray(weights, dtype=float)
    mean = w @ W / w.sum()
    dev = W - mean
    mle = ((dev * w[:, None]).T @ dev / w.sum()).reshape(M, K, M, K)
    idx = np.arange(M)
    sigma0: np.ndarray = np.zeros((M, K, M, K))
    sigma0[idx, :, idx, :] = mle[idx, :, idx, :]
    sigma0 = sigma0.reshape(p, p)
    if jitter_floor is None:
        # Relative to the weights' own size: an absolute floor vanishes next to large weights, and
        # on identical demos (zero spread) leaves EM's normal equations numerically singular.
        jitter_floor = max(FLAT_RTOL * float(np.mean(mean**2)), 1e-12)
    jitter = prior_jitter * max(np.trace(sigma0) / p, jitter_floor)
    sigma0 += jitter * np.eye(p)
    v0 = p + 1 if prior_dof is None else float(prior_dof)
    if v0 <= p - 1:
        raise TPProMPError(f'prior_dof must exceed dim(w) - 1 = {p - 1}, got {v0}')
    return (v0 + p + 1) * sigma0, v0, sigma0


def _prediction(
    psi: np.ndarray, mean: np.ndarray, cov: np.ndarray, noise_var: np.ndarray
) -> np.ndarray:
    """
    Predicted mean and standard deviation, both (Z, M), at the phases of psi (Z, K).

    Cov full (p, p) or per-dimension blocks (M, K, K).
    """
    M, K = noise_var.shape[0], psi.shape[1]
    blocks = cov if cov.ndim == 3 else _dim_blocks(cov[None], M, K)[0]  # (M, K, K)
    var = np.einsum('mtk,tk->tm', psi @ blocks, psi) + noise_var
    return np.concatenate([psi @ mean.reshape(M, K).T, np.sqrt(var)], axis=1)


def _null_directions(stats: Statistics, weights: np.ndarray) -> np.ndarray:
    """
    Return sum_n w_n times the projector on the common null space of the G_n, (K, K).

    The weight directions no demo's phases reach (eigenvalues of sum_n w_n G_n below
    NULL_RTOL of the largest, e.g. K > T with shared phases); zero when there are none.
    The same in every iteration of one EM (its demo weights are fixed): made once per EM.
    """
    gw = np.bincount(stats.group, weights, len(stats.first))  # summed per group, in order
    lam, U = np.linalg.eigh(np.tensordot(gw, stats.G[stats.first], 1))
    null = U[:, lam <= NULL_RTOL * lam.max()]  # (K, n_null)
    return gw.sum() * null @ null.T


def _mean_step(
    stats: Statistics,
    post: _Posterior,
    mean: np.ndarray,
    noise_var: np.ndarray,
    weights: np.ndarray,
    flat: np.ndarray,
) -> np.ndarray:
    """
    Return the ECME change of the mean (Liu & Rubin 1994), (p,).

    The change maximises sum_n w_n log p(y_n | mean, cov, noise_var) for the
    E-step's cov and noise_var.

    The normal equations sum_n w_n Phi_n^T C_n^-1 Phi_n delta = sum_n w_n Phi_n^T C_n^-1 r_n, with
    Phi_n^T C_n^-1 = cov^-1 S_n Phi_n^T R^-1, become (sum_n w_n S_n H_n) delta = sum_n w_n S_n e_n
    (e_n = Phi_n^T R^-1 r_n, S_n e_n = m_n - mean), H_n = diag(1/noise_var) kron G_n: products
    only, no difference of large terms, and S_n H_n has eigenvalues in [0, 1).  EM's own mean
    update takes only the fraction of this step that the
    data explain, which on short demos leaves the mean creeping for hundreds of iterations.
    Weight directions that no demo's phases reach (the common null space of the G_n, e.g. K > T
    with shared phases) leave the objective flat; there the mean keeps its value: ``flat``
    (:func:`_null_directions`), added to the normal equations, gives those directions, where
    sum_n w_n S_n H_n is zero, the scale of the rest and a zero step.
    """
    N, K, M = stats.B.shape
    p = M * K
    Hb = (
        stats.G[stats.first][:, None] / noise_var[None, :, None, None]
    )  # (G, M, K, K) blocks of H_g
    gw = post.group_weights(weights)
    rhs = weights @ (post.m - mean)  # sum_n w_n S_n e_n, S_n e_n = m_n - mean: no pass over S_n
    try:
        if post.S.ndim == 4:  # block-diagonal cov: one system per dim
            SH = np.tensordot(gw, post.S @ Hb, 1) + flat  # sum_g w_g S_g H_g, per dim
            return np.linalg.solve(SH, rhs.reshape(M, K, 1))[..., 0].reshape(p)
        SH = np.zeros((M, p, K))
        for g, S in enumerate(post.S):
            SH += gw[g] * (
                S.reshape(p, M, K).transpose(1, 0, 2) @ Hb[g]
            )  # columns of S_g H_g, by dim
        SH = SH.transpose(1, 0, 2).reshape(p, p)
        if flat.any():
            SH += np.kron(np.eye(M), flat)
        return np.linalg.solve(SH, rhs)
    except np.linalg.LinAlgError:
        raise CovarianceError('EM mean step: the normal equations are singular') from None


def _converged(changes: Sequence[float], tol: float) -> bool:
    """
    Whether the prediction has settled.

    The last change c_k over the geometric estimate of all the movement still to come, c_k / (1 -
    r) with r = c_k / c_(k-1), is within tol.
    """
    if len(changes) < 2:
        return False
    last, prev = changes[-1], changes[-2]
    return last <= tol * (1.0 - last / prev) if prev > 0 else last == 0


@contextmanager
def demos_too_short_said(stats: Statistics) -> Iterator[None]:
    """
    Add to a CovarianceError of the fit within that demos shorter than the basis were its cause.

    The ridge fit interpolates a demo of fewer samples than basis functions, so EM starts at
    no noise and its weights wander until a covariance fails (pouring demos of 5 - 11 samples).
    """
    try:
        yield
    except CovarianceError as e:
        K = stats.B.shape[1]
        if stats.T.min() >= K:
            raise
        raise CovarianceError(
            f'{e}: the shortest demo has {stats.T.min():.0f} samples, fewer than the basis has '
            f'functions ({K}); fit with fewer RBFs (n_rbf) or longer demos') from None


def em(
    stats: Statistics,
    mean: np.ndarray,
    cov: np.ndarray,
    noise_var: np.ndarray,
    S0: np.ndarray,
    v0: float,
    weights: np.ndarray,
    max_iter: int,
    tol: float,
    min_noise_var: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[float], list[float], bool]:
    """
    MAP-ECME for one weight Gaussian; demo n counts with weight weights[n] (responsibilities).

    cov starts full (p, p) or block diagonal, as per-dimension blocks (M, K, K):
    then the first iteration's posteriors are block diagonal too and cost M
    K x K factorisations instead of p x p ones.

    Each iteration: E-step at (mean, cov, noise_var); the mean that maximises the
    objective for that cov and noise (:func:`_mean_step`); then the EM update of
    cov and noise_var for that mean.  Neither step can decrease
    sum_n weights[n] log p(y_n | theta) + log p(theta), recorded per iteration.
    After each iteration the predicted mean and standard deviation at
    CHECK_PHASES are compared with the previous ones; the largest absolute
    change (units of the data) is recorded and decides convergence
    (:func:`_converged`).  Returns (mean, cov, noise_var, objective history,
    prediction changes, converged).

    Iterations: on recordings of their own lengths and stamps (every demo at
    phases of its own, about as many samples as basis functions) EM takes 4 - 5
    iterations where demos sharing one phase set take 2, and 11 on 45 such
    demos: the noise variances start at the ridge fit's residual, a fraction
    of the noise when the fit nearly interpolates, and EM moves variance from
    the weights to the noise slowly (the changes shrink by 0.4 - 0.65 an
    iteration); with shared phases that trade leaves the prediction unchanged.
    Started at the converged noise the same fits take 2 iterations.  Settling
    the noise first by EM over block-diagonal covariances (cheap iterations)
    saved full iterations on 20 - 30 samples but cost more than it saved in
    the validation of auto, so it is not done (bench/bench_core.py, realistic
    shape).
    """
    N, K, M = stats.B.shape
    p = M * K
    n_eff = weights.sum()
    psi = stats.basis(CHECK_PHASES)
    before = _prediction(psi, mean, cov, noise_var)
    S0_blocks = _dim_blocks(S0[None], M, K)[0]
    flat = _null_directions(stats, weights)
    history, changes, low_rank = [], [], None
    for _ in range(max_iter):
        post = posterior(stats, mean, cov, noise_var, low_rank)
        trace = np.vdot(post.cov_inv, S0 if cov.ndim == 2 else S0_blocks)  # tr(cov^-1 S0)
        history.append(
            float(weights @ post.loglik - 0.5 * (v0 + p + 1) * post.logdet_cov - 0.5 * trace)
        )
        delta = _mean_step(stats, post, mean, noise_var, weights, flat)
        mean = mean + delta
        post.shift_mean(delta)
        # M-step for cov and noise given q(w_n) = N(m_n, S_n) and the new mean.
        dev = post.m - mean
        S_sum, c = post.cov_sum(weights), v0 + p + 1 + n_eff
        cov = (S0 + (dev * weights[:, None]).T @ dev
               + (S_sum if S_sum.ndim == 2 else _block_diagonal(S_sum))) / c
        cov = 0.5 * (cov + cov.T)
        # after block-diagonal posteriors cov is blocks + rank N, for the next E-step's Woodbury
        low_rank = (None if S_sum.ndim == 2 or not low_rank_pays(p, len(dev))
                    else ((S0_blocks + S_sum) / c, dev.T * np.sqrt(weights / c)))
        noise_var = np.maximum(weights @ expected_sse(stats, post) / (weights @ stats.T),
                               min_noise_var)
        after = _prediction(psi, mean, cov, noise_var)
        changes.append(float(np.abs(after - before).max()))
        before = after
        if _converged(changes, tol):
            return mean, cov, noise_var, history, changes, True
    return (
        mean,
        (cov if cov.ndim == 2 else _block_diagonal(cov)),
        noise_var,
        history,
        changes,
        False,
    )


def _frozen(a: ArrayLike) -> np.ndarray:
    """Return a read-only float array; a copy unless `a` is one nobody else can write."""
    a = np.asarray(a, dtype=float)
    if a.flags.writeable or a.base is not None:
        a = a.copy()
        a.setflags(write=False)
    return a


@lru_cache(maxsize=8)
def _folded_entries(M: int, b: int, K: int) -> tuple[np.ndarray, ...]:
    """
    Return what :func:`marginals_at` reads of a (M K, M K) weight covariance, and how.

    The feature pairs k <= l (``ku``, ``lu``) and their weights (``half``: 1, and 1/2 where
    k = l); the dimension pairs d <= e of each diagonal b x b block (``d``, ``e``); and the
    flat indices of Sigma_w[r, d, k, e, l] and Sigma_w[r, d, l, e, k] (``first``, ``mirror``,
    (K (K + 1) / 2, M / b x b (b + 1) / 2)), dimension-major weights: row (r b + d) K + k.
    """
    ku, lu = np.triu_indices(K)
    d, e = np.triu_indices(b)
    rows = (np.arange(M // b)[:, None] * b + d) * K  # (M / b, P): the rows' dimensions
    cols = (np.arange(M // b)[:, None] * b + e) * K
    first = (rows + ku[:, None, None]) * (M * K) + cols + lu[:, None, None]
    mirror = (rows + lu[:, None, None]) * (M * K) + cols + ku[:, None, None]
    return (ku, lu, np.where(ku == lu, 0.5, 1.0), d, e, first.reshape(len(ku), -1),
            mirror.reshape(len(ku), -1))


def marginals_at(
    promps: Sequence[ProMP], psi: np.ndarray, block: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """
    Return :meth:`ProMP.marginal_at` of ProMPs on one basis and of one dimension, stacked.

    E.g. a mixture's components at a plan's phases (their frames' marginals, TP-ProMP eq. 8):
    (Phi_t Sigma_w Phi_t^T)_(r, d, e) = sum_kl psi_k psi_l Sigma_w[r, d, k, e, l] =
    sum_{k <= l} psi_k psi_l (Sigma_w[r, d, k, e, l] + Sigma_w[r, d, l, e, k]) / (1 + [k = l]),
    so one matrix product of the K (K + 1) / 2 products psi_k psi_l at every phase with those
    sums, of every ProMP and the dimension pairs d <= e, mirrored (exactly symmetric; 28 of
    49 for 7-D blocks), gives them all: half the multiplications of the K^2 pairs.

    Parameters
    ----------
    promps : sequence of ProMP
        C ProMPs of M dimensions on one basis.
    psi : array, shape (T, K)
        The basis values at the phases.
    block : int, optional
        As :meth:`ProMP.marginal`.

    Returns
    -------
    mean : array, shape (C, T, M)
        Phi_t mu_w of each.
    cov : array, shape (C, T, M, M), or (C, T, M // block, block, block) with ``block``
        Phi_t Sigma_w Phi_t^T + Sigma_eps of each, observation noise included.

    """
    M, K = promps[0].n_dims, psi.shape[1]
    b = M if block is None else block
    if M % b:
        raise TPProMPError(f'block size {b} does not divide {M} dims')
    C, T, n = len(promps), len(psi), M // b
    ku, lu, half, d, e, first, mirror = _folded_entries(M, b, K)
    # Phi_t = I_M kron psi_t^T on dimension-major weights: (Phi_t mu_w)_m = psi_t . mu_w[m]
    mean = np.stack([psi @ p.mean.reshape(M, K).T for p in promps])
    pairs = np.concatenate([np.take(p.cov, first) + np.take(p.cov, mirror) for p in promps],
                           axis=1)  # (K (K + 1) / 2, C n P)
    cov = np.empty((C, T, n, b, b))
    cov[..., d, e] = cov[..., e, d] = ((psi[:, ku] * psi[:, lu] * half) @ pairs).reshape(
        T, C, n, len(d)).transpose(1, 0, 2, 3)
    noise = np.stack([p.noise_var.reshape(n, b) for p in promps])
    cov.reshape(C, T, n, -1)[..., ::b + 1] += noise[:, None]  # + Sigma_eps
    return mean, (cov[:, :, 0] if block is None else cov)


class ViaPointUpdate(NamedTuple):
    """
    A ProMP conditioned on via-points (:meth:`ProMP.via_point_update`).

    mean (p,): the conditioned weight mean; rows (n, p): Y, the conditioned weight covariance
    being Sigma_w - Y^T Y; log_evidence: log N(y; H mu_w, H Sigma_w H^T + Sigma_y).
    """

    mean: np.ndarray
    rows: np.ndarray
    log_evidence: float


class ProMP:
    """
    A ProMP: weight distribution N(mean, cov) over a basis, plus observation noise.

    mean (M*K,), cov (M*K, M*K), noise_var (M,): all read-only after construction.
    """

    def __init__(
        self,
        basis: Basis,
        mean: ArrayLike,
        cov: ArrayLike,
        noise_var: ArrayLike,
        summary: dict[str, Any] | None = None,
    ) -> None:
        self.basis = basis
        K = basis.n_features
        mean, cov, noise_var = (
            _frozen(mean).reshape(-1),
            _frozen(cov),
            _frozen(noise_var).reshape(-1),
        )
        M = noise_var.shape[0]
        if mean.shape != (M * K,) or cov.shape != (M * K, M * K):
            raise TPProMPError(
                f'ProMP: with {M} dims and {K} basis functions expected mean ({M * K},) and cov '
                f'({M * K}, {M * K}), got {mean.shape} and {cov.shape}'
            )
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(cov)) and np.all(noise_var > 0)):
            raise CovarianceError('ProMP: parameters must be finite with positive noise variances')
        self.mean, self.cov, self.noise_var = mean, cov, noise_var
        self.summary = dict(summary or {})

    @property
    def n_dims(self) -> int:
        return self.noise_var.shape[0]

    @property
    def n_weights(self) -> int:
        return self.mean.shape[0]

    # -- learning ---------------------------------------------------------------
    @classmethod
    def fit(
        cls,
        trajectories: Sequence[tuple[ArrayLike, ArrayLike]],
        basis: Basis | None = None,
        learner: str = 'em',
        *,
        max_iter: int = 100,
        tol: float = 1e-5,
        init: ProMP | None = None,
        ridge: float = 1e-6,
        prior_jitter: float = 1e-4,
        prior_dof: float | None = None,
        min_noise_var: float = 1e-12,
    ) -> ProMP:
        """
        Fit to trajectories [(phases (T_n,), values (T_n, M)), ...]; lengths may differ.

        learner 'em' (default): MAP-ECME (:func:`em`).  It stops when the
        predicted mean and standard deviation of every dimension, at 101 phases
        in [0, 1], have settled to within tol (in the data's units: metres for
        positions) -- the last change divided by (1 - the ratio of the last two
        changes), the geometric estimate of all the change still to come -- or
        after max_iter iterations.  tol=0 runs exactly max_iter iterations.
        init: a ProMP on the same basis and dimensions to start EM from (warm
        start, e.g. a fit to a superset of the demos); by default EM starts at
        the demos' ridge weights and the prior's mode.  The prior always comes
        from these demos.  The summary records per iteration the objective
        and the largest prediction change.
        learner 'ridge': per-demo ridge least squares, then the sample mean
        and covariance of the weights (plus prior_jitter * mean variance * I).
        """
        basis = basis or Basis()
        check_regularisers(ridge, prior_jitter)
        trajectories = as_trajectories(trajectories)
        if len(trajectories) < 2:
            raise TPProMPError(
                f'need at least 2 demonstrations to learn a distribution, got {len(trajectories)}'
            )
        stats = Statistics(basis, trajectories)
        N, K, M = stats.B.shape
        p = M * K
        W = stats.ridge_weights(ridge)
        mean = W.mean(axis=0)
        noise_var = np.maximum(stats.residual_var(W), min_noise_var)
        if learner == 'ridge':
            dev = W - mean
            cov = dev.T @ dev / (N - 1)
            cov += prior_jitter * max(np.trace(cov) / p, 1e-12) * np.eye(p)
            return cls(basis, mean, cov, noise_var, {'learner': 'ridge', 'n_demos': N})
        if learner != 'em':
            raise TPProMPError(f"learner must be 'em' or 'ridge', got {learner!r}")
        if not (np.isfinite(tol) and tol >= 0):
            raise TPProMPError(
                f'tol must be a finite change >= 0 (data units, e.g. metres), got {tol!r}'
            )

        S0, v0, sigma0 = niw_prior(W, np.ones(N), M, K, prior_jitter, prior_dof)
        cov = _dim_blocks(sigma0[None], M, K)[0]  # the prior's mode is block diagonal
        if init is not None:
            if not isinstance(init, ProMP) or init.basis != basis or init.n_dims != M:
                raise TPProMPError(
                    f'init: expected a ProMP on {basis} with {M} dims to start EM from, got '
                    + (
                        f'one on {init.basis} with {init.n_dims} dims'
                        if isinstance(init, ProMP)
                        else type(init).__name__
                    )
                )
            mean, cov, noise_var = init.mean, init.cov, init.noise_var
        with demos_too_short_said(stats):
            mean, cov, noise_var, history, changes, converged = em(
                stats, mean, cov, noise_var, S0, v0, np.ones(N), max_iter, tol, min_noise_var
            )
        summary = {
            'learner': 'em',
            'n_demos': N,
            'n_iter': len(history),
            'converged': converged,
            'objective': history,
            'prediction_change': changes,
        }
        return cls(basis, mean, cov, noise_var, summary)

    # -- distribution over trajectories -------------------------------------------
    def marginal(
        self, phases: ArrayLike, block: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the distribution of y at each phase, the weights integrated out.

        N(Phi_t mu_w, Phi_t Sigma_w Phi_t^T + Sigma_eps) (Paraschos et al. 2013).

        Parameters
        ----------
        phases : array_like, shape (T,)
            Phases z_t in [0, 1].
        block : int, optional
            Only the diagonal ``block`` x ``block`` blocks of the covariance (e.g. one per task
            frame); default the whole covariance.

        Returns
        -------
        mean : array, shape (T, M)
            Phi_t mu_w.
        cov : array, shape (T, M, M), or (T, M // block, block, block) with ``block``
            Phi_t Sigma_w Phi_t^T + Sigma_eps, observation noise included.

        """
        return self.marginal_at(self.basis(phases), block)

    def marginal_at(
        self, psi: np.ndarray, block: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return :meth:`marginal` from the basis values psi (T, K) at the phases."""
        mean, cov = marginals_at([self], psi, block)
        return mean[0], cov[0]

    # -- conditioning ---------------------------------------------------------------
    def condition(
        self,
        phases: ArrayLike,
        values: ArrayLike,
        covs: ArrayLike,
        observed: ArrayLike | None = None,
    ) -> ProMP:
        """
        Condition the weights on via-points y(z_v) = values[v] with noise covs[v] (eq. 10-11).

        The Gaussian conditioning of w on H w + noise = y (Paraschos et al. 2013; TP-ProMP
        eq. 10-11), with H the observed rows of Phi at the via-points' phases:
        mu_w' = mu_w + Sigma_w H^T (H Sigma_w H^T + Sigma_y)^-1 (y - H mu_w),
        Sigma_w' = Sigma_w - Sigma_w H^T (H Sigma_w H^T + Sigma_y)^-1 H Sigma_w.

        Parameters
        ----------
        phases : array_like, shape (V,)
            The via-points' phases.
        values : array_like, shape (V, M)
            Their values (entries not observed are ignored).
        covs : array_like, shape (V, M, M)
            Their noise covariances, independent between via-points.
        observed : array_like of bool, shape (V, M), optional
            The entries each via-point constrains; default all.

        Returns
        -------
        ProMP
            The conditioned ProMP; this one is unchanged.

        """
        return self.updated(self.via_point_update(phases, values, covs, observed))

    def updated(self, update: ViaPointUpdate) -> ProMP:
        """Return the ProMP of a :meth:`via_point_update` of this one."""
        return ProMP(
            self.basis,
            update.mean,
            self.cov - update.rows.T @ update.rows,  # eq. 11
            self.noise_var,
            self.summary,
        )

    @cached_property
    def end_gain(self) -> tuple[np.ndarray, np.ndarray]:
        """
        Return psi(1) (K,) and (H_e Sigma_w H_e^T)^-1 H_e Sigma_w (M, p), H_e: Phi at phase 1.

        The gain of the end state: the weight covariance given it is
        (I - Sigma_w H_e^T (H_e Sigma_w H_e^T)^-1 H_e) Sigma_w (:func:`.observe.end_kept`,
        eq. O2).  Made once per ProMP (a ProMP is immutable): a followed motion keeps the
        same modes' ends at every update.
        """
        M, K = self.n_dims, self.basis.n_features
        psi = self.basis(np.ones(1))[0]  # (K,)
        # H_e Sigma_w: row m is psi^T times the K rows of Sigma_w of dimension m (matrix-vector
        # products, not einsums)
        end_rows = psi @ self.cov.reshape(M, K, -1)  # (M, p)
        end_cov = end_rows.reshape(M, M, K) @ psi
        end_cov += 1e-12 * np.trace(end_cov) / M * np.eye(M)
        return psi, np.linalg.solve(end_cov, end_rows)

    def via_point_update(
        self,
        phases: ArrayLike,
        values: ArrayLike,
        covs: ArrayLike,
        observed: ArrayLike | None = None,
    ) -> ViaPointUpdate:
        """
        Return the Gaussian conditioning of the weights on via-points, its covariance as rows.

        Arguments as :meth:`condition`.  With H Sigma_w H^T + Sigma_y = L L^T and
        Y = L^-1 H Sigma_w, the conditioned covariance is Sigma_w - Y^T Y: a prediction needs
        only Y's projection on the basis at its phases, not the (p, p) matrix.
        """
        psi = self.basis(phases, 'via-point phases')  # (V, K)
        V, M, K = len(psi), self.n_dims, self.basis.n_features
        # H Sigma_w: row (v, m) is psi_v^T times the K rows of Sigma_w of dimension m, which
        # are its K columns too (Sigma_w is symmetric): one matrix product
        HS = (self.cov.reshape(-1, K) @ psi.T).reshape(-1, M, V).transpose(2, 1, 0)
        HS = HS.reshape(V * M, -1)
        # H Sigma_w H^T + Sigma_y, Sigma_y block diagonal: independent between via-points
        innovation_cov = (HS.reshape(-1, K) @ psi.T).reshape(V * M, M, V).transpose(0, 2, 1)
        innovation_cov = innovation_cov.reshape(V * M, -1)
        for v, cov in enumerate(np.reshape(covs, (V, M, M))):
            innovation_cov[v * M:(v + 1) * M, v * M:(v + 1) * M] += cov
        residual = np.reshape(values, -1) - (psi @ self.mean.reshape(M, K).T).reshape(-1)
        if observed is not None:  # keep the observed rows
            sel = np.asarray(observed, bool).reshape(-1)
            HS, innovation_cov, residual = HS[sel], innovation_cov[sel][:, sel], residual[sel]
        L, info = dpotrf(innovation_cov, lower=1, clean=1)
        if info:
            raise CovarianceError('via-point covariance makes the conditioning singular')
        # L^-1 times the few rows of H Sigma_w: one triangular product (trmm), many times
        # faster than a triangular solve (trsm) on these shapes, with errors of the same order,
        # and 1.6x a general one (gemm: 224 rows of 350 weights, 0.80 -> 0.48 ms)
        L_inv = dtrtri(L, lower=1)[0]
        Y, r = dtrmm(1.0, L_inv, HS, lower=1), L_inv @ residual
        log_evidence = -0.5 * (r @ r + len(r) * LOG_2PI) - np.log(L.diagonal()).sum()
        # mu_w' = mu_w + Sigma_w H^T (L L^T)^-1 (y - H mu_w) = mu_w + Y^T L^-1 (y - H mu_w)
        return ViaPointUpdate(self.mean + Y.T @ r, Y, float(log_evidence))
