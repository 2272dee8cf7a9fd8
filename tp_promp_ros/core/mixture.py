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
Gaussian mixture over ProMP weights for multi-modal demos (TP-ProMP, sec. II-E).

    w_n ~ sum_c pi_c N(mu_c, Sigma_c),   y_n | w_n ~ N(Phi_n w_n, Sigma_eps)

Step 1 clusters the N demos by EM in which each E-step keeps every demo's
weight uncertainty: the responsibility of component c for demo n uses the
marginal likelihood N(y_n; Phi_n mu_c, Phi_n Sigma_c Phi_n^T + Sigma_eps), not
a least-squares point estimate.  Component covariances are block diagonal
across trajectory dimensions during clustering (see :func:`_cluster` for why
not strictly diagonal), with a MAP Normal-Inverse-Wishart prior (k0 = 0, m0 = 0,
v0 = dim(w) + 1, S0 = (v0 + dim(w) + 1) blockdiag of the component's
least-squares covariance).  Step 2 refines one full-covariance ProMP per
component with the core EM, weighting demos by their responsibilities and
starting from the step-1 parameters.  The number of components is given, or
chosen over a range by cross-validated likelihood.

`point_estimate_gmm_labels` is the baseline of Ewerton et al. (2015):
least-squares weights, then a plain diagonal GMM on them.
"""

from dataclasses import dataclass
from typing import Any, Sequence
import warnings

import numpy as np
from numpy.typing import ArrayLike
from scipy.cluster.vq import kmeans2
from scipy.special import logsumexp

from .basis import Basis
from .errors import TPProMPError
from .promp import (as_trajectories, check_regularisers, demos_too_short_said, em, expected_sse,
                    niw_prior, posterior, ProMP, Statistics)

#: Responsibility below which a demo is left out of a component's step-2 EM.
MIN_RESPONSIBILITY = 1e-8
#: Fewest demos a mixture component is fit from.
DEMOS_PER_COMPONENT = 2


@dataclass
class MixtureFit:
    """
    Result of :func:`fit_mixture`.

    Pi (C,), one ProMP per component, responsibilities (N, C), and the held-out log-likelihood of
    each component count tried.
    """

    weights: np.ndarray
    components: list[ProMP]
    responsibilities: np.ndarray
    heldout_loglik: dict[int, float]
    summary: dict[str, Any]

    @property
    def labels(self) -> np.ndarray:
        return np.argmax(self.responsibilities, axis=1)


def _trajectory_features(
    stats: Statistics, W: np.ndarray, basis: Basis, n_phases: int = 50
) -> np.ndarray:
    """Each demo's least-squares fit at common phases, (N, n_phases * M), in the data's units."""
    N, K, M = stats.B.shape
    psi = basis(np.linspace(0.0, 1.0, n_phases))
    return np.einsum('tk,nmk->ntm', psi, W.reshape(N, M, K)).reshape(N, -1)


def _initial_labeling(
    X: np.ndarray, C: int, rng: np.random.Generator, n_init: int
) -> np.ndarray:
    """
    Return the initial labeling of the demos' features X (N, F; metres, quaternion entries) in C.

    The lowest within-group sum of squares (the k-means objective) of n_init k-means++
    labelings whose groups have :data:`DEMOS_PER_COMPONENT` demos or more (where none has,
    one demo stands apart: non-empty groups).  Why k-means and not a GMM on the features: with
    5 - 8 demos a group's variance per feature comes from 2 - 4 of them, so a GMM with a
    variance per group and feature (F of them, 700 on pouring) finds the labeling whose
    groups happen to be tightest in a few features, where k-means shares one variance among
    all: of 60 realistic pouring splits (6 demos, 3 of each pour) a diagonal GMM refining
    these labelings split 43 by the pours, k-means 58.  Choosing here rather than by the
    weight-space likelihood after step 1 is deliberate: on the pouring task that likelihood
    preferred splits by small timing differences (early versus late pours) over the true
    modes (93 % against 100 % over 40 splits).
    """
    if C == 1:
        return np.zeros(len(X), int)
    # k-means++ draws demos by index: it runs on the demos sorted by their features, so that
    # neither the groups nor their numbering (the order of equally weighted modes) depends on
    # the order the demos came in
    order = np.lexsort(X.T[::-1])
    Xs = X[order]
    if np.ptp(Xs, axis=0).max() == 0.0:  # k-means++ would divide 0 by 0, every cluster empty
        raise TPProMPError(f'mixture: the {len(X)} demos follow the same trajectory: nothing '
                           f'to split into {C} components; give n_components=1')
    with warnings.catch_warnings():  # a start that leaves a group empty is skipped below
        warnings.filterwarnings('ignore', 'One of the clusters is empty', UserWarning)
        starts = [kmeans2(Xs, C, minit='++', seed=rng)[1] for _ in range(n_init)]
    fits = ([s for s in starts if _big_enough(s, C, DEMOS_PER_COMPONENT)]
            or [s for s in starts if _big_enough(s, C, 1)])
    if not fits:
        raise TPProMPError(
            f'mixture: could not split {len(X)} demos into {C} non-empty components'
        )
    labels = np.empty(len(X), int)
    labels[order] = min(fits, key=lambda f: _within_sum_of_squares(Xs, f, C))
    return labels


def _within_sum_of_squares(X: np.ndarray, labels: np.ndarray, C: int) -> float:
    """Return the k-means objective: sum_c sum_{n in c} |x_n - mean_c|^2 of X (N, F)."""
    return float(sum(((X[labels == c] - X[labels == c].mean(axis=0)) ** 2).sum()
                     for c in range(C)))


def _big_enough(labels: np.ndarray, C: int, least: int) -> bool:
    """Tell whether each of the C groups of ``labels`` (N,) has ``least`` demos or more."""
    return bool(np.bincount(labels, minlength=C).min() >= least)


def _cluster(
    stats: Statistics,
    W: np.ndarray,
    labels: np.ndarray,
    noise_var: np.ndarray,
    prior_jitter: float,
    jitter_floor: float,
    max_iter: int,
    tol: float,
    min_noise_var: float,
) -> dict[str, Any]:
    """
    Step 1: EM over (pi, mu_c, Sigma_c, Sigma_eps) from an initial hard labeling.

    Sigma_c is kept block diagonal across trajectory dimensions (one K x K block
    per dimension): the weights of one dimension move together when a demo's
    path shifts, and a strictly diagonal Sigma_c makes such shared variation
    look like many independent surprises, which then outweighs the few
    features that tell the modes apart.
    """
    N, K, M = stats.B.shape
    p = M * K
    C = labels.max() + 1
    resp = np.eye(C)[labels]
    idx = np.arange(M)
    blocks0 = []
    for c in range(C):
        s0, v0, _ = niw_prior(W, resp[:, c], M, K, prior_jitter, None, jitter_floor)
        blocks0.append(s0.reshape(M, K, M, K)[idx, :, idx, :])
    S0 = np.array(blocks0)  # (C, M, K, K)
    cov = S0 / (v0 + p + 1)  # the prior's mode
    mu = resp.T @ W / resp.sum(axis=0)[:, None]
    pi = resp.mean(axis=0)
    history = []
    for it in range(max_iter):
        posts = [posterior(stats, mu[c], cov[c], noise_var) for c in range(C)]
        log_joint = np.log(np.maximum(pi, 1e-300)) + np.stack(
            [post.loglik for post in posts], axis=1
        )
        lse = logsumexp(log_joint, axis=1)
        resp = np.exp(log_joint - lse[:, None])
        logdet = 2 * np.log(np.diagonal(np.linalg.cholesky(cov), axis1=-2, axis2=-1)).sum(
            axis=(1, 2)
        )
        trace = np.trace(np.linalg.solve(cov, S0), axis1=-2, axis2=-1).sum(axis=1)
        history.append(float(lse.sum() + (-(v0 + p + 1) / 2 * logdet - 0.5 * trace).sum()))
        if it and history[-1] - history[-2] <= tol * stats.T.sum() * M:
            break
        Nc = resp.sum(axis=0)
        pi = Nc / N
        sse = np.zeros(M)
        for c, post in enumerate(posts):
            if Nc[c] > MIN_RESPONSIBILITY:
                mu[c] = resp[:, c] @ post.m / Nc[c]
                dev = (post.m - mu[c]).reshape(N, M, K)
                scatter = np.einsum('n,nmk,nml->mkl', resp[:, c], dev, dev) + post.cov_sum(
                    resp[:, c]
                )
                cov[c] = (S0[c] + scatter) / (v0 + p + 1 + Nc[c])
            sse += resp[:, c] @ expected_sse(stats, post)
        noise_var = np.maximum(sse / stats.T.sum(), min_noise_var)
    return {
        'pi': pi,
        'mu': mu,
        'cov': cov,
        'noise_var': noise_var,
        'resp': resp,
        'loglik': float(lse.sum()),
        'objective': history,
    }


def _heldout_loglik(
    stats: Statistics,
    W: np.ndarray,
    labels: np.ndarray,
    noise_var: np.ndarray,
    n_folds: int,
    options: tuple[Any, ...],
) -> float:
    """
    Cross-validated log-likelihood of a step-1 mixture started from `labels`.

    The demos are split into n_folds interleaved folds; each fold's demos are
    scored, log sum_c pi_c p(y_n | c), under the mixture fit to the other folds.
    """
    N = len(labels)
    total = 0.0
    for f in range(n_folds):
        test = np.arange(f, N, n_folds)
        train = np.setdiff1d(np.arange(N), test)
        _, compact = np.unique(
            labels[train], return_inverse=True
        )  # a component may lose all its demos
        fit = _cluster(stats.subset(train), W[train], compact, noise_var, *options)
        held = stats.subset(test)
        ll = np.stack(
            [
                posterior(held, fit['mu'][c], fit['cov'][c], fit['noise_var']).loglik
                for c in range(len(fit['pi']))
            ],
            axis=1,
        )
        total += logsumexp(np.log(np.maximum(fit['pi'], 1e-300)) + ll, axis=1).sum()
    return float(total)


def _component_counts(
    n_components: int | None, component_range: Sequence[int], N: int
) -> list[int]:
    """Return the component counts to try for N demos (:data:`DEMOS_PER_COMPONENT` at least)."""
    k = DEMOS_PER_COMPONENT
    if n_components is not None:
        candidates = [int(n_components)]
        if candidates[0] < 1 or (candidates[0] > 1 and k * candidates[0] > N):
            raise TPProMPError(
                f'mixture: {candidates[0]} components need at least {k * candidates[0]} demos '
                f'({k} per component), got {N}'
            )
        return candidates
    candidates = [
        C
        for C in range(int(component_range[0]), int(component_range[1]) + 1)
        if C >= 1 and (C == 1 or k * C <= N)
    ]
    if not candidates:
        raise TPProMPError(
            f'mixture: no component count in {tuple(component_range)} fits {N} demos'
        )
    return candidates


def fit_mixture(
    trajectories: Sequence[tuple[ArrayLike, ArrayLike]],
    basis: Basis,
    n_components: int | None = None,
    component_range: Sequence[int] = (1, 4),
    *,
    n_init: int = 10,
    n_folds: int = 4,
    seed: int = 0,
    max_iter: int = 100,
    tol: float = 1e-5,
    cluster_tol: float = 1e-4,
    ridge: float = 1e-6,
    prior_jitter: float = 1e-4,
    min_noise_var: float = 1e-12,
) -> MixtureFit:
    """
    Mixture of ProMPs over trajectories [(phases (T_n,), values (T_n, M)), ...].

    Step 1 stops when an iteration gains less than cluster_tol nats per
    observed scalar; step 2 as :meth:`ProMP.fit` with tol (data units).

    n_components: C, or None to choose C in component_range (inclusive) by
    cross-validated likelihood (n_folds interleaved folds of demos).  BIC was
    tried first and measured unfit here: each component's prior is built from
    its own demos, so the covariances are neither free parameters nor fixed
    ones; counting them made BIC keep one component on clearly bimodal toy
    demos, not counting them made it split unimodal ones.
    The initial labeling comes from the demos' least-squares fits at common
    phases (see :func:`_initial_labeling`).
    """
    check_regularisers(ridge, prior_jitter)
    trajectories = as_trajectories(trajectories)
    N = len(trajectories)
    candidates = _component_counts(n_components, component_range, N)
    stats = Statistics(basis, trajectories)
    _, K, M = stats.B.shape
    W = stats.ridge_weights(ridge)
    noise_var = np.maximum(stats.residual_var(W), min_noise_var)
    jitter_floor = W.var(axis=0).mean()
    features = _trajectory_features(stats, W, basis)
    rng = np.random.default_rng(seed)
    options = (prior_jitter, jitter_floor, max_iter, cluster_tol, min_noise_var)
    fits: dict[int, dict[str, Any]] = {}
    heldout: dict[int, float] = {}
    for C in candidates:
        fits[C] = _cluster(
            stats, W, _initial_labeling(features, C, rng, n_init), noise_var, *options
        )
        if len(candidates) > 1:
            heldout[C] = _heldout_loglik(
                stats, W, fits[C]['resp'].argmax(axis=1), noise_var, min(n_folds, N), options
            )
    C = max(heldout, key=heldout.__getitem__) if heldout else candidates[0]
    step1 = fits[C]
    components = []
    for c in range(C):
        r = step1['resp'][:, c]
        keep = np.flatnonzero(r > MIN_RESPONSIBILITY)
        sub = stats.subset(keep)
        S0, v0, _ = niw_prior(W[keep], r[keep], M, K, prior_jitter, None, jitter_floor)
        with demos_too_short_said(sub):
            mean, cov, noise, history, _, converged = em(
                sub,
                step1['mu'][c],
                step1['cov'][c],
                step1['noise_var'],
                S0,
                v0,
                r[keep],
                max_iter,
                tol,
                min_noise_var,
            )
        components.append(
            ProMP(
                basis,
                mean,
                cov,
                noise,
                {
                    'learner': 'em',
                    'n_demos': float(r.sum()),
                    'n_iter': len(history),
                    'converged': converged,
                },
            )
        )
    summary = {
        'learner': 'em-mixture',
        'n_components': C,
        'clustering_objective': step1['objective'],
        'heldout_loglik': {str(k): v for k, v in heldout.items()},
    }
    return MixtureFit(step1['pi'], components, step1['resp'], heldout, summary)


def _diagonal_gmm(
    X: np.ndarray, labels: np.ndarray, reg_covar: float = 1e-6, max_iter: int = 200
) -> tuple[np.ndarray, float]:
    """
    EM of a diagonal-covariance GMM on points X (N, F) from an initial labeling.

    reg_covar is added to every variance, relative to the mean variance of X.
    Returns (labels (N,), log-likelihood).
    """
    N = len(X)
    C = labels.max() + 1
    floor = reg_covar * X.var(axis=0).mean() + 1e-300
    resp = np.eye(C)[labels]
    prev = -np.inf
    for _ in range(max_iter):
        Nc = resp.sum(axis=0) + 1e-300
        mu = resp.T @ X / Nc[:, None]
        var = np.stack([resp[:, c] @ (X - mu[c]) ** 2 / Nc[c] for c in range(C)]) + floor
        log_joint = np.log(Nc / N) - 0.5 * (
            np.log(2 * np.pi * var).sum(axis=1)
            + (((X[:, None] - mu[None]) ** 2) / var[None]).sum(axis=2)
        )
        lse = logsumexp(log_joint, axis=1)
        resp = np.exp(log_joint - lse[:, None])
        if lse.sum() - prev < 1e-9 * abs(lse.sum()):
            break
        prev = lse.sum()
    return resp.argmax(axis=1), float(lse.sum())


def point_estimate_gmm_labels(
    trajectories: Sequence[tuple[ArrayLike, ArrayLike]],
    basis: Basis,
    n_components: int,
    *,
    seed: int = 0,
    n_init: int = 5,
    ridge: float = 1e-6,
    reg_covar: float = 1e-6,
) -> np.ndarray:
    """Baseline (Ewerton et al. 2015): a diagonal GMM on least-squares weights; labels (N,)."""
    trajectories = as_trajectories(trajectories)
    W = Statistics(basis, trajectories).ridge_weights(ridge)
    rng = np.random.default_rng(seed)
    fits = [
        _diagonal_gmm(W, kmeans2(W, n_components, minit='++', seed=rng)[1], reg_covar)
        for _ in range(n_init)
    ]
    return max(fits, key=lambda f: f[1])[0]
