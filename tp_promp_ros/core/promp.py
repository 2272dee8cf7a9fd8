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
recorded per iteration.  Each distinct posterior precision is factorised once
(LAPACK potrf) and inverted from that factor (potri).

Weights are laid out dimension-major: w[m * K + k] is weight k of dimension m.
"""

from __future__ import annotations

import functools
from typing import Any, Literal, NamedTuple, overload, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg.lapack import dpotrf, dpotri, dtrtri

from .basis import Basis, keep
from .demos import check_phases
from .errors import CovarianceError, TPProMPError

LOG_2PI = np.log(2.0 * np.pi)
#: Phases at which EM compares successive predictions to decide convergence.
CHECK_PHASES = np.linspace(0.0, 1.0, 101)
#: Eigenvalues of sum_n G_n below this fraction of the largest span weight directions no phase
#: reaches.
NULL_RTOL = 1e-10
#: With no spread in the demos the prior's variance floor is this fraction of the mean squared
#: weight (times prior_jitter): a relative std of 1e-7, far below any demo's spread.
FLAT_RTOL = 1e-10


#: Symmetric 3x3 matrices are packed as their entries (0,0) (0,1) (0,2) (1,1) (1,2) (2,2), the
#: order of np.triu_indices(3) and of the marginal blocks' pairs d <= e.
_UNPACK = np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]])
# cofactor (i, j) of packed a = a[u1] a[u2] - a[v1] a[v2]; per layout (the packed pairs (i, j) or
# all 9 entries) the indices are arranged ((u1, v1), (u2, v2)), so that one product and one
# difference give every cofactor
_COF = np.array(
    [[3, 5, 4, 4], [2, 4, 1, 5], [1, 4, 2, 3], [0, 5, 2, 2], [1, 2, 0, 4], [0, 3, 1, 1]]
).T[[0, 2, 1, 3]]
_COFACTORS = {False: _COF.reshape(2, 2, 6), True: _COF[:, _UNPACK.ravel()].reshape(2, 2, 9)}


def inverse_sym3(a: np.ndarray, full: bool = False, out: np.ndarray | None = None) -> np.ndarray:
    """
    Inverse of symmetric 3x3 matrices, packed entries first (6, ...), by the adjugate.

    Returns the packed entries (6, ...) or all 9 (9, ...), in ``out`` if given.  One batched
    closed form on whole rows, exactly symmetric; its relative error is the matrices' condition
    number times eps, as for a solve.  Both layouts start with row 0, which gives the determinant.
    """
    f = a.take(_COFACTORS[full], axis=0)  # (2, 2, 6 or 9, ...)
    products = f[0] * f[1]
    cof = products[0] - products[1]
    det = (a[:3] * cof[:3]).sum(axis=0)
    if not det.min() > 0:  # also catches NaN
        raise CovarianceError(
            'product of Gaussians: a covariance is singular or not positive definite'
        )
    return np.divide(cof, det, out=out)


def _cholesky(S: np.ndarray, what: str) -> np.ndarray:
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise CovarianceError(f'{what}: not positive definite') from None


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


def _spd_inverse(A: np.ndarray, what: str) -> tuple[np.ndarray, float]:
    """
    A^-1 and log det A of one SPD matrix from a single Cholesky factor (LAPACK potrf, then potri).

    A is overwritten.  potri forms L^-T L^-1 from the factor, a third of the
    work of a dense inverse and no second factorisation.
    """
    c, info = dpotrf(A.T, lower=1, clean=1, overwrite_a=1)  # A.T: Fortran order, in place
    if info:
        raise CovarianceError(f'{what}: not positive definite')
    logdet = 2.0 * np.log(np.diagonal(c)).sum()
    inv, info = dpotri(c, lower=1, overwrite_c=1)  # lower triangle, upper zero
    if info:
        raise CovarianceError(f'{what}: singular')
    full = inv + inv.T
    full[np.diag_indices(len(full))] *= 0.5
    return full, logdet


class _Posterior:
    """
    The E-step's result: q(w_n) = N(m[n], S[group[n]]) and log p(y_n | theta) per demo.

    S holds one covariance per distinct G_n, full (G, p, p) or per-dimension
    blocks (G, M, K, K); cov_inv and logdet_cov are those of the weight covariance; e[n] =
    Phi_n^T R^-1 (y_n - Phi_n mean), (N, p).
    """

    def __init__(
        self,
        m: np.ndarray,
        S: np.ndarray,
        group: np.ndarray,
        loglik: np.ndarray,
        cov_inv: np.ndarray,
        logdet_cov: float,
        e: np.ndarray,
    ) -> None:
        self.m, self.S, self.group, self.loglik = m, S, group, loglik
        self.cov_inv, self.logdet_cov, self.e = cov_inv, logdet_cov, e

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
    stats: Statistics, mean: np.ndarray, cov: np.ndarray, noise_var: np.ndarray
) -> _Posterior:
    """
    E-step: posterior N(m_n, S_n) of each demo's weights and log p(y_n | theta).

    As a :class:`_Posterior`.

    cov is the full (M K, M K) weight covariance, or its per-dimension blocks
    (M, K, K) when it is block diagonal (then every S_n is too).  Precision
    P_n = cov^-1 + diag(1/noise_var) kron G_n, factorised once per distinct
    G_n; the marginal likelihood uses Woodbury and the determinant lemma in
    weight space, so no (T M) x (T M) matrix is ever formed.
    """
    N, K, M = stats.B.shape
    p = M * K
    mu = mean.reshape(M, K)
    GR = (
        stats.G[stats.first][:, None] / noise_var[None, :, None, None]
    )  # (G, M, K, K) blocks of Phi^T R^-1 Phi
    e = (stats.B / noise_var).transpose(0, 2, 1) - np.einsum(
        'nkl,ml->nmk', stats.G, mu
    ) / noise_var[
        :, None
    ]  # Phi^T R^-1 (y - Phi mean)
    logdet_P = np.empty(len(stats.first))
    if cov.ndim == 3:
        L = _cholesky(cov, 'weight covariance')
        logdet_cov = 2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum()
        cov_inv = np.linalg.solve(cov, np.broadcast_to(np.eye(K), cov.shape))
        P = cov_inv[None] + GR  # (G, M, K, K)
        logdet_P = 2.0 * np.log(np.diagonal(np.linalg.cholesky(P), axis1=-2, axis2=-1)).sum(
            axis=(1, 2)
        )
        S = np.linalg.inv(P)
        S = 0.5 * (S + np.swapaxes(S, -1, -2))
        Se = (S[stats.group] @ e[..., None])[..., 0]
        m = mean + Se.reshape(N, p)  # m_n = S_n (Bn + cov^-1 mean)
        eSe = np.einsum('nmk,nmk->n', e, Se)
    else:
        cov_inv, logdet_cov = _spd_inverse(np.array(cov), 'weight covariance')
        idx = np.arange(M)
        e = e.reshape(N, p)
        S = np.empty((len(stats.first), p, p))
        Se = np.empty((N, p))
        for g in range(len(S)):
            P = cov_inv.copy()
            P.reshape(M, K, M, K)[idx, :, idx, :] += GR[g]
            S[g], logdet_P[g] = _spd_inverse(P, 'posterior weight precision')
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
    return _Posterior(m, S, stats.group, loglik, cov_inv, logdet_cov, e.reshape(N, p))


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


def _mean_step(
    stats: Statistics,
    post: _Posterior,
    mean: np.ndarray,
    noise_var: np.ndarray,
    weights: np.ndarray,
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
    with shared phases) leave the objective flat; there the mean keeps its value.
    """
    N, K, M = stats.B.shape
    p = M * K
    Hb = (
        stats.G[stats.first][:, None] / noise_var[None, :, None, None]
    )  # (G, M, K, K) blocks of H_g
    gw = post.group_weights(weights)
    we = post.group_sum(weights[:, None] * post.e)  # (G, p)
    lam, U = np.linalg.eigh(np.tensordot(gw, stats.G[stats.first], 1))
    null = U[:, lam <= NULL_RTOL * lam.max()]  # (K, n_null)
    # sum_n w_n S_n H_n is zero on the null directions; give them the scale of the rest, and a zero
    # step.
    flat = gw.sum() * null @ null.T
    try:
        if post.S.ndim == 4:  # block-diagonal cov: one system per dim
            SH = np.einsum('g,gmkl,gmlj->mkj', gw, post.S, Hb) + flat
            rhs = np.einsum('gmkl,gml->mk', post.S, we.reshape(-1, M, K))
            return np.linalg.solve(SH, rhs[..., None])[..., 0].reshape(p)
        SH = np.zeros((M, p, K))
        for g, S in enumerate(post.S):
            SH += gw[g] * (
                S.reshape(p, M, K).transpose(1, 0, 2) @ Hb[g]
            )  # columns of S_g H_g, by dim
        SH = SH.transpose(1, 0, 2).reshape(p, p)
        if null.size:
            SH += np.kron(np.eye(M), flat)
        return np.linalg.solve(SH, np.einsum('gpq,gq->p', post.S, we))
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
    """
    N, K, M = stats.B.shape
    p = M * K
    n_eff = weights.sum()
    psi = stats.basis(CHECK_PHASES)
    before = _prediction(psi, mean, cov, noise_var)
    S0_blocks = _dim_blocks(S0[None], M, K)[0]
    history, changes = [], []
    for _ in range(max_iter):
        post = posterior(stats, mean, cov, noise_var)
        trace = np.sum(
            post.cov_inv * (S0 if cov.ndim == 2 else S0_blocks)
        )  # tr(cov^-1 S0), S0 symmetric
        history.append(
            float(weights @ post.loglik - 0.5 * (v0 + p + 1) * post.logdet_cov - 0.5 * trace)
        )
        delta = _mean_step(stats, post, mean, noise_var, weights)
        mean = mean + delta
        post.shift_mean(delta)
        # M-step for cov and noise given q(w_n) = N(m_n, S_n) and the new mean.
        dev = post.m - mean
        S_sum = post.cov_sum(weights)
        cov = (
            S0
            + (dev * weights[:, None]).T @ dev
            + (S_sum if S_sum.ndim == 2 else _block_diagonal(S_sum))
        ) / (v0 + p + 1 + n_eff)
        cov = 0.5 * (cov + cov.T)
        noise_var = np.maximum(
            weights @ expected_sse(stats, post) / (weights @ stats.T), min_noise_var
        )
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


@functools.lru_cache(maxsize=16)
def _packing(M: int, K: int, block: int) -> tuple[np.ndarray, ...]:
    """
    Return flat indices into an (M K, M K) covariance: two (P, R * npairs) arrays.

    They index S_de[k, l] and S_de[l, k] for every diagonal block r, pair d <= e
    of its dims and pair k <= l of weights.
    """
    if M % block:
        raise TPProMPError(f'block size {block} does not divide {M} dims')
    k, l = np.triu_indices(K)  # noqa: E741, the paper's index names
    d, e = np.triu_indices(block)
    rows = (np.arange(M // block)[:, None] * block + d[None, :]).reshape(
        -1
    )  # (R * npairs,) dim of d
    cols = (np.arange(M // block)[:, None] * block + e[None, :]).reshape(-1)
    p = M * K
    upper = (rows[None, :] * K + k[:, None]) * p + cols[None, :] * K + l[:, None]
    lower = (rows[None, :] * K + l[:, None]) * p + cols[None, :] * K + k[:, None]
    for a in (k, l, d, e, upper, lower):
        a.setflags(write=False)
    return k, l, d, e, upper, lower


@functools.lru_cache(maxsize=16)
def _block_pairs(M: int, block: int) -> np.ndarray:
    """Return flat indices into (M, M) of each diagonal block's entries d <= e, (M // block, P)."""
    d, e = np.triu_indices(block)
    start = np.arange(M // block)[:, None] * block
    index = (start + d) * M + start + e
    index.setflags(write=False)
    return index


def _frozen(a: ArrayLike) -> np.ndarray:
    """Return a read-only float array; a copy unless `a` is one nobody else can write."""
    a = np.asarray(a, dtype=float)
    if a.flags.writeable or a.base is not None:
        a = a.copy()
        a.setflags(write=False)
    return a


class _Gain(NamedTuple):
    """
    A Kalman step of :meth:`ProMP.condition` but its values.

    L_inv: inverse of the Cholesky factor of H cov H^T + C; Y = L_inv H cov; rows: the
    conditioned ProMP's whole downdate (earlier steps' rows, then Y); y_mean = H mean;
    log_det: log det of that factor; by_cov: the conditioned ProMPs' shared :class:`_CovBlocks`.
    """

    L_inv: np.ndarray
    Y: np.ndarray
    rows: np.ndarray
    y_mean: np.ndarray
    log_det: float
    by_cov: dict[tuple[bytes, int], _CovBlocks]


class _CovBlocks:
    """The packed diagonal covariance blocks at some phases (read-only) and their precision."""

    __slots__ = ('upper', 'precision')

    def __init__(self, upper: np.ndarray) -> None:
        self.upper = upper
        self.precision: np.ndarray | None = None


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
        self._cov: np.ndarray | None
        self.mean, self._cov, self.noise_var = mean, cov, noise_var
        self.summary = dict(summary or {})
        # cov = root's cov - downdate^T downdate: conditioning adds rows to the downdate and leaves
        # the (p, p) matrix unformed until someone asks for it (see :meth:`condition`).
        self._root, self._downdate = self, np.zeros((0, mean.shape[0]))
        self._blocks: dict[int, tuple[Any, ...]] = {}
        self._pairs: dict[tuple[bytes, int], tuple[np.ndarray, np.ndarray]] = {}
        self._observations: dict[
            tuple[bytes, bytes | None], tuple[np.ndarray, np.ndarray, np.ndarray]
        ] = {}
        self._gains: dict[tuple[bytes, bytes | None, bytes], _Gain] = {}
        # what depends on the covariance alone, shared by the ProMPs conditioned alike (_Gain)
        self._by_cov: dict[tuple[bytes, int], _CovBlocks] = {}

    def _downdated(self, mean: np.ndarray, gain: _Gain) -> ProMP:
        """
        Return a ProMP with this one's basis and noise, the given mean (taken over), gain's cov.

        That is the root's cov - gain.rows^T gain.rows; what depends on it alone is shared with
        every ProMP of the same gain.
        """
        out = object.__new__(ProMP)
        out.basis, out.noise_var, out.summary = self.basis, self.noise_var, dict(self.summary)
        mean.setflags(write=False)
        out.mean, out._cov = mean, None
        out._root, out._downdate, out._by_cov = self._root, gain.rows, gain.by_cov
        out._blocks, out._pairs, out._observations, out._gains = {}, {}, {}, {}
        return out

    @property
    def cov(self) -> np.ndarray:
        """Return the weight covariance (M*K, M*K), read-only."""
        if self._cov is None:
            cov = self._root.cov - self._downdate.T @ self._downdate  # syrk: symmetric
            cov.setflags(write=False)
            self._cov = cov
        return self._cov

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
    def _packed_blocks(self, block: int) -> tuple[Any, ...]:
        """
        Return the diagonal blocks of cov for groups of `block` dims, packed for one product.

        psi^T S_de psi = sum_{k<=l} psi_k psi_l (S_de + S_de^T)_kl (halved on k = l), so
        each block (r, d<=e) becomes one column over the K (K + 1) / 2 pairs k <= l.
        Returns (k, l, d, e, packed (P, R * npairs)): the pairs k <= l and d <= e, and the columns.
        """
        if block not in self._blocks:
            k, l, d, e, upper, lower = _packing(self.n_dims, self.basis.n_features, block)
            flat = self.cov.reshape(-1)
            self._blocks[block] = (
                k,
                l,
                d,
                e,
                0.5 * (flat[upper] + flat[lower]) * (1 + (k != l))[:, None],
            )
        return self._blocks[block]

    def _pair_marginal(self, z: np.ndarray, b: int) -> tuple[np.ndarray, np.ndarray]:
        """
        Mean (M, T) and the entries d <= e of the diagonal b x b covariance blocks.

        (npairs, M // b, T), observation noise included, at checked phases z: phases last, the
        layout of the frame fusion, so that each step there works on whole rows.  Kept per phases
        (read-only): a node predicts at the same phases again and again.
        """
        key = (z.tobytes(), b)
        pair = self._pairs.get(key)
        if pair is None:
            mean = self.mean.reshape(self.n_dims, -1) @ self.basis.at_checked(z).T
            mean.setflags(write=False)
            pair = keep(self._pairs, key, (mean, self._cov_blocks(z, b).upper))
        return pair

    def _cov_blocks(self, z: np.ndarray, b: int) -> _CovBlocks:
        """Return the diagonal b x b covariance blocks at checked phases z (see _pair_marginal)."""
        key = (z.tobytes(), b)
        blocks = self._by_cov.get(key)
        if blocks is not None:
            return blocks
        psi = self.basis.at_checked(z)
        M, K, T = self.n_dims, self.basis.n_features, len(z)
        if self._root is self:
            k, l, d, e, packed = self._packed_blocks(b)
            upper = ((psi[:, k] * psi[:, l]) @ packed).reshape(T, M // b, len(d))
            diag = d == e
            upper[:, :, diag] += self.noise_var.reshape(M // b, b)[:, d[diag]]
            upper = np.ascontiguousarray(upper.transpose(2, 1, 0))  # psi^T S_de psi
        else:
            # root blocks - Z^T Z per phase, Z (J, M) = the downdate's J rows projected on psi;
            # the whole M x M product in one batched call beats picking the blocks first
            J = len(self._downdate)
            Z = (self._downdate.reshape(J * M, K) @ np.ascontiguousarray(psi.T)).reshape(
                J, M, T
            ).T
            gram = (Z @ Z.transpose(0, 2, 1)).reshape(T, M * M)  # (T, M, J) (T, J, M)
            upper = self._root._cov_blocks(z, b).upper - gram.take(
                _block_pairs(M, b), axis=1
            ).transpose(2, 1, 0)
        upper.setflags(write=False)
        return keep(self._by_cov, key, _CovBlocks(upper))

    def _block_precision(self, z: np.ndarray) -> np.ndarray:
        """
        Return the inverse of each diagonal 3 x 3 covariance block, all 9 entries (9, M // 3, T).

        At checked phases z, observation noise included; kept with the blocks.
        """
        blocks = self._cov_blocks(z, 3)
        if blocks.precision is None:
            precision = inverse_sym3(blocks.upper, full=True)
            precision.setflags(write=False)
            blocks.precision = precision
        return blocks.precision

    def marginal(
        self, phases: ArrayLike, block: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Mean (T, M) and covariance of y at each phase, including observation noise.

        block=None: full covariance (T, M, M).  block=b: only the diagonal
        b x b blocks, (T, M // b, b, b) -- e.g. one block per task frame.
        The mean is read-only.
        """
        z = check_phases(phases)
        M = self.n_dims
        b = M if block is None else block
        mean, upper = self._pair_marginal(z, b)
        d, e = _packing(M, self.basis.n_features, b)[2:4]
        cov = np.empty((len(z), M // b, b, b))
        cov[:, :, d, e] = cov[:, :, e, d] = upper.transpose(2, 1, 0)
        return (mean.T, cov[:, 0]) if block is None else (mean.T, cov)

    def sample(
        self,
        phases: ArrayLike,
        n_samples: int,
        rng: int | np.random.Generator | None = None,
        noise: bool = True,
    ) -> np.ndarray:
        """Trajectories (n_samples, T, M) drawn from the weight distribution."""
        rng = np.random.default_rng(rng)
        psi = self.basis(phases)
        M, K = self.n_dims, self.basis.n_features
        L = _cholesky(self.cov, 'weight covariance')
        w = self.mean + rng.standard_normal((n_samples, self.n_weights)) @ L.T
        y = np.einsum('nmk,tk->ntm', w.reshape(n_samples, M, K), psi)
        if noise:
            y = y + rng.standard_normal(y.shape) * np.sqrt(self.noise_var)
        return y

    def log_likelihood(self, trajectories: Sequence[tuple[ArrayLike, ArrayLike]]) -> np.ndarray:
        """Log p(y_n | mean, cov, noise_var) of each trajectory, weights integrated out."""
        trajectories = as_trajectories(trajectories)
        if trajectories[0][1].shape[1] != self.n_dims:
            raise TPProMPError(
                f'trajectories have {trajectories[0][1].shape[1]} dims, the ProMP {self.n_dims}'
            )
        return posterior(
            Statistics(self.basis, trajectories), self.mean, self.cov, self.noise_var
        ).loglik

    # -- conditioning ---------------------------------------------------------------
    @overload
    def condition(
        self,
        phases: ArrayLike,
        values: ArrayLike,
        covs: ArrayLike,
        observed: ArrayLike | None = None,
        return_log_evidence: Literal[False] = False,
    ) -> ProMP: ...

    @overload
    def condition(
        self,
        phases: ArrayLike,
        values: ArrayLike,
        covs: ArrayLike,
        observed: ArrayLike | None,
        return_log_evidence: Literal[True],
    ) -> tuple[ProMP, float]: ...

    @overload
    def condition(
        self,
        phases: ArrayLike,
        values: ArrayLike,
        covs: ArrayLike,
        observed: ArrayLike | None = None,
        *,
        return_log_evidence: Literal[True],
    ) -> tuple[ProMP, float]: ...

    def condition(
        self,
        phases: ArrayLike,
        values: ArrayLike,
        covs: ArrayLike,
        observed: ArrayLike | None = None,
        return_log_evidence: bool = False,
    ) -> ProMP | tuple[ProMP, float]:
        """
        Condition the weights on y(z_v) = values[v] +- covs[v] (Paraschos et al. 2013, eq. 10-11).

        phases (V,), values (V, M), covs (V, M, M); observed (V, M) bool marks
        the components each via-point constrains (default: all).  Returns a new
        ProMP (this one is unchanged) and, if asked, the log evidence
        log N(values; H mean, H cov H^T + covs) of the via-points under this ProMP.
        """
        z = check_phases(phases, 'via-point phases')
        V, M = z.shape[0], self.n_dims
        values = np.asarray(values, dtype=float).reshape(V, M)
        covs = np.asarray(covs, dtype=float).reshape(V, M, M)
        observed = (
            np.ones((V, M), bool) if observed is None else np.asarray(observed, bool).reshape(V, M)
        )
        sel = observed.reshape(-1)
        obs_cov = np.einsum('vij,vw->viwj', covs, np.eye(V)).reshape(V * M, V * M)[sel][
            :, sel
        ]  # blockdiag
        conditioned, log_evidence = self._kalman(
            z, None if sel.all() else observed, values[observed], obs_cov
        )
        return (conditioned, log_evidence) if return_log_evidence else conditioned

    def _observation(
        self, z: np.ndarray, observed: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        H cov (n, p), H cov H^T (n, n) and H mean (n,) of the observed entries at phases z.

        z: checked phases (V,); observed: (V, M) bool, or None for all.  They depend on neither
        the observed values nor their noise, so they are kept per phases and mask (read-only): a
        node conditions at the same via-point phases as the scene moves.
        """
        key = (z.tobytes(), None if observed is None else observed.tobytes())
        if key not in self._observations:
            V, M, K = len(z), self.n_dims, self.basis.n_features
            psi, p = self.basis.at_checked(z), M * K  # (V, K)
            # cov is symmetric, so its row m K + k is its column: H cov in one product, (V, M, p)
            HS = (self._root.cov.reshape(p * M, K) @ psi.T).reshape(p, M, V).transpose(2, 1, 0)
            HS = HS.reshape(V * M, p) if observed is None else HS[observed]
            if len(self._downdate):
                HY = np.einsum('vk,jmk->vmj', psi, self._downdate.reshape(-1, M, K))  # (V, M, J)
                HY = HY.reshape(V * M, -1) if observed is None else HY[observed]
                HS = HS - HY @ self._downdate
            HSH = (
                (HS.reshape(-1, K) @ psi.T).reshape(len(HS), M, V).transpose(0, 2, 1)
            ).reshape(len(HS), V * M)
            y_mean = (psi @ self.mean.reshape(M, K).T).reshape(-1)
            if observed is not None:
                sel = observed.reshape(-1)
                HSH, y_mean = HSH[:, sel], y_mean[sel]
            for a in (HS, HSH, y_mean):
                a.setflags(write=False)
            keep(self._observations, key, (HS, HSH, y_mean))
        return self._observations[key]

    def _kalman(
        self,
        z: np.ndarray,
        observed: np.ndarray | None,
        values: np.ndarray,
        obs_cov: np.ndarray,
        keep_gain: bool = False,
    ) -> tuple[ProMP, float]:
        """
        Return the conditioned ProMP and the log evidence, for checked input.

        z (V,) checked phases, observed (V, M) bool or None for all, values (n,) the observed
        entries, obs_cov (n, n) their noise covariance.  keep_gain: keep the :meth:`_gain` per
        phases, mask and noise, for a caller that conditions with the same noise again.
        """
        if not keep_gain:
            gain = self._gain(z, observed, obs_cov)
        else:
            key = (
                z.tobytes(), None if observed is None else observed.tobytes(), obs_cov.tobytes()
            )
            kept = self._gains.get(key)
            gain = kept if kept is not None else self._gain(z, observed, obs_cov)
            keep(self._gains, key, gain)  # the most recently used last
        innovation = gain.L_inv @ (values - gain.y_mean)
        conditioned = self._downdated(self.mean + gain.Y.T @ innovation, gain)
        log_evidence = -0.5 * (innovation @ innovation + len(innovation) * LOG_2PI) - gain.log_det
        return conditioned, float(log_evidence)

    def _gain(self, z: np.ndarray, observed: np.ndarray | None, obs_cov: np.ndarray) -> _Gain:
        """
        Return what conditioning on values with noise obs_cov at phases z needs but the values.

        It depends on the phases and the noise only: a node conditions on the same via-points
        with the same std as the scene moves, and an isotropic std is the same in every frame of
        every scene, so :class:`.TPProMP` keeps it then (_kalman's keep_gain).
        """
        HS, HSH, y_mean = self._observation(z, observed)
        L, info = dpotrf(HSH + obs_cov, lower=1, clean=1)
        if info:
            raise CovarianceError('via-point covariance makes the conditioning singular')
        # With H cov H^T + C = L L^T and Y = L^-1 H cov, the new cov is cov - Y^T Y: kept as the
        # rows Y until asked for, since predictions need only Y's projection onto the basis.
        # L^-1 (n x n, triangular) times H cov: for these few rows and many columns one product
        # is many times faster than a triangular solve (trsm), with errors of the same order.
        L_inv, _ = dtrtri(L, lower=1)  # L's diagonal is positive
        Y = L_inv @ HS
        rows = np.concatenate([self._downdate, Y]) if len(self._downdate) else Y
        for a in (L_inv, Y, rows):
            a.setflags(write=False)
        return _Gain(L_inv, Y, rows, y_mean, float(np.log(L.diagonal()).sum()), {})
