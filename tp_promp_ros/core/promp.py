"""Probabilistic Movement Primitive: a Gaussian over basis-function weights.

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
this keeps cov well conditioned.  Each EM step cannot decrease the objective
sum_n log p(y_n | theta) + log p(theta), which is recorded per iteration.

Weights are laid out dimension-major: w[m * K + k] is weight k of dimension m.
"""

import functools

import numpy as np
from scipy.linalg import cho_solve, solve_triangular

from .basis import Basis
from .demos import check_phases
from .errors import CovarianceError, TPProMPError

LOG_2PI = np.log(2.0 * np.pi)


def _cholesky(S, what):
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise CovarianceError(f'{what}: not positive definite') from None


def _as_trajectories(trajectories):
    out = []
    for i, (z, y) in enumerate(trajectories):
        z = check_phases(z, f'trajectory {i} phases')
        y = np.asarray(y, dtype=float)
        if y.ndim != 2 or y.shape[0] != z.shape[0]:
            raise TPProMPError(f'trajectory {i}: values must be (T, M) with T = {z.shape[0]} phases, got {y.shape}')
        out.append((z, y))
    if out and len({y.shape[1] for _, y in out}) != 1:
        raise TPProMPError(f'trajectories differ in dimension: {sorted({y.shape[1] for _, y in out})}')
    return out


class _Statistics:
    """Per-demo sufficient statistics: G_n = sum_t psi psi^T, B_n = sum_t psi y^T, yy_n = sum_t y^2.

    Phi_n^T Sigma_eps^-1 Phi_n = diag(1 / noise_var) kron G_n, so one K x K
    matrix per demo replaces the (T M) x (M K) observation matrix.
    """

    def __init__(self, basis, trajectories):
        psis = [basis(z) for z, _ in trajectories]
        self.G = np.stack([p.T @ p for p in psis])                            # (N, K, K)
        self.B = np.stack([p.T @ y for p, (_, y) in zip(psis, trajectories)])  # (N, K, M)
        self.yy = np.stack([(y * y).sum(axis=0) for _, y in trajectories])     # (N, M)
        self.T = np.array([y.shape[0] for _, y in trajectories], dtype=float)  # (N,)

    def subset(self, index):
        """The statistics of the demos at `index`."""
        sub = object.__new__(_Statistics)
        sub.G, sub.B, sub.yy, sub.T = self.G[index], self.B[index], self.yy[index], self.T[index]
        return sub

    def ridge_weights(self, ridge):
        """Least-squares weights per demo, (N, M*K), with penalty ridge * T_n."""
        N, K, M = self.B.shape
        reg = (ridge * self.T)[:, None, None] * np.eye(K)
        W = np.linalg.solve(self.G + reg, self.B)                              # (N, K, M)
        return W.transpose(0, 2, 1).reshape(N, M * K)

    def residual_var(self, weights):
        """Mean squared residual per dimension of weights (N, M*K), ignoring their uncertainty."""
        N, K, M = self.B.shape
        W = weights.reshape(N, M, K)
        sse = self.yy - 2 * np.einsum('nmk,nkm->nm', W, self.B) + np.einsum('nmk,nkl,nml->nm', W, self.G, W)
        return sse.sum(axis=0) / self.T.sum()


def _posterior(stats, mean, cov, noise_var):
    """E-step: posterior N(m_n, S_n) of each demo's weights and log p(y_n | theta).

    cov is the full (M K, M K) weight covariance, or its per-dimension blocks
    (M, K, K) when it is block diagonal (then every S_n is too, and is returned
    as (N, M, K, K)).  Precision P_n = cov^-1 + diag(1/noise_var) kron G_n; the
    marginal likelihood uses Woodbury and the determinant lemma in weight space,
    so no (T M) x (T M) matrix is ever formed.
    """
    N, K, M = stats.B.shape
    p = M * K
    mu = mean.reshape(M, K)
    GR = stats.G[:, None] / noise_var[None, :, None, None]                    # (N, M, K, K) blocks of Phi^T R^-1 Phi
    Bn = (stats.B / noise_var).transpose(0, 2, 1)                              # (N, M, K)   Phi^T R^-1 y
    e = Bn - (GR @ mu[..., None])[..., 0]                                      # Phi^T R^-1 (y - Phi mean)
    L = _cholesky(cov, 'weight covariance')
    logdet_cov = 2.0 * np.log(np.diagonal(L, axis1=-2, axis2=-1)).sum()
    if cov.ndim == 3:
        cov_inv = np.linalg.solve(cov, np.broadcast_to(np.eye(K), cov.shape))
        P = cov_inv[None] + GR                                                 # (N, M, K, K)
        Lp = np.linalg.cholesky(P)
        S = np.linalg.inv(P)
        S = 0.5 * (S + np.swapaxes(S, -1, -2))
        m = (S @ (Bn + (cov_inv @ mu[..., None])[..., 0])[..., None])[..., 0].reshape(N, p)
        eSe = np.einsum('nmk,nmk->n', e, (S @ e[..., None])[..., 0])
    else:
        cov_inv = cho_solve((L, True), np.eye(p))
        idx = np.arange(M)
        P = np.broadcast_to(cov_inv, (N, p, p)).copy()
        P.reshape(N, M, K, M, K)[:, idx, :, idx, :] += np.moveaxis(GR, 1, 0)
        Lp = np.linalg.cholesky(P)
        S = np.linalg.inv(P)
        S = 0.5 * (S + S.transpose(0, 2, 1))
        m = np.einsum('npq,nq->np', S, Bn.reshape(N, p) + cov_inv @ mean)
        e = e.reshape(N, p)
        eSe = np.einsum('np,np->n', e, np.einsum('npq,nq->np', S, e))
    # log N(y; Phi mean, Phi cov Phi^T + Sigma_eps) with r = y - Phi mean
    rr = (stats.yy - 2 * np.einsum('mk,nkm->nm', mu, stats.B) + np.einsum('mk,nkl,ml->nm', mu, stats.G, mu)) / noise_var
    logdet_P = 2.0 * np.log(np.diagonal(Lp, axis1=-2, axis2=-1)).reshape(N, -1).sum(axis=1)
    logdet = stats.T * np.log(noise_var).sum() + logdet_cov + logdet_P
    loglik = -0.5 * (rr.sum(axis=1) - eSe + logdet + stats.T * M * LOG_2PI)
    return m, S, loglik


def _dim_blocks(S, M, K):
    """Per-dimension diagonal blocks (N, M, K, K) of posterior covariances, full or already blocked."""
    if S.ndim == 4:
        return S
    idx = np.arange(M)
    return np.moveaxis(S.reshape(len(S), M, K, M, K)[:, idx, :, idx, :], 0, 1)


def _sse(stats, m, S):
    """E[sum_t |y_nt - Phi_t w_n|^2] per demo and dimension, (N, M), under q(w_n) = N(m_n, S_n)."""
    N, K, M = stats.B.shape
    W = m.reshape(N, M, K)
    return (stats.yy - 2 * np.einsum('nmk,nkm->nm', W, stats.B) + np.einsum('nmk,nkl,nml->nm', W, stats.G, W)
            + np.einsum('nkl,nmlk->nm', stats.G, _dim_blocks(S, M, K)))


def niw_prior(W, weights, M, K, prior_jitter=1e-4, prior_dof=None, jitter_floor=None):
    """Normal-Inverse-Wishart prior (k0 = 0) on a weight covariance from point estimates W (N, M*K).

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
    sigma0 = np.zeros((M, K, M, K))
    sigma0[idx, :, idx, :] = mle[idx, :, idx, :]
    sigma0 = sigma0.reshape(p, p)
    jitter = prior_jitter * max(np.trace(sigma0) / p, 1e-12 if jitter_floor is None else jitter_floor)
    sigma0 += jitter * np.eye(p)
    v0 = p + 1 if prior_dof is None else float(prior_dof)
    if v0 <= p - 1:
        raise TPProMPError(f'prior_dof must exceed dim(w) - 1 = {p - 1}, got {v0}')
    return (v0 + p + 1) * sigma0, v0, sigma0


def _em(stats, mean, cov, noise_var, S0, v0, weights, max_iter, tol, min_noise_var):
    """MAP-EM for one weight Gaussian; demo n counts with weight weights[n] (responsibilities).

    Returns (mean, cov, noise_var, objective history, converged).  Each
    iteration cannot decrease sum_n weights[n] log p(y_n | theta) + log p(theta).
    """
    N, K, M = stats.B.shape
    p = M * K
    n_eff = weights.sum()
    history = []
    for it in range(max_iter):
        m, S, loglik = _posterior(stats, mean, cov, noise_var)
        L = np.linalg.cholesky(cov)
        log_prior = -(v0 + p + 1) * np.log(np.diag(L)).sum() - 0.5 * np.trace(cho_solve((L, True), S0))
        history.append(float(weights @ loglik + log_prior))
        if it and history[-1] - history[-2] <= tol * (weights @ stats.T) * M:
            return mean, cov, noise_var, history, True
        # M-step: MAP mean, covariance and noise given q(w_n) = N(m_n, S_n).
        mean = weights @ m / n_eff
        dev = m - mean
        cov = (S0 + (dev * weights[:, None]).T @ dev + np.tensordot(weights, S, 1)) / (v0 + p + 1 + n_eff)
        cov = 0.5 * (cov + cov.T)
        noise_var = np.maximum(weights @ _sse(stats, m, S) / (weights @ stats.T), min_noise_var)
    return mean, cov, noise_var, history, False


@functools.lru_cache(maxsize=16)
def _packing(M, K, block):
    """Flat indices into an (M K, M K) covariance of S_de[k, l] and S_de[l, k] for every diagonal
    block r, pair d <= e of its dims and pair k <= l of weights: two (P, R * npairs) arrays."""
    if M % block:
        raise TPProMPError(f'block size {block} does not divide {M} dims')
    k, l = np.triu_indices(K)
    d, e = np.triu_indices(block)
    rows = (np.arange(M // block)[:, None] * block + d[None, :]).reshape(-1)       # (R * npairs,) dim of d
    cols = (np.arange(M // block)[:, None] * block + e[None, :]).reshape(-1)
    p = M * K
    upper = (rows[None, :] * K + k[:, None]) * p + cols[None, :] * K + l[:, None]
    lower = (rows[None, :] * K + l[:, None]) * p + cols[None, :] * K + k[:, None]
    for a in (k, l, d, e, upper, lower):
        a.setflags(write=False)
    return k, l, d, e, upper, lower


def _frozen(a):
    """A read-only float array; copies unless `a` already is one that nobody else can write."""
    a = np.asarray(a, dtype=float)
    if a.flags.writeable or a.base is not None:
        a = a.copy()
        a.setflags(write=False)
    return a


class ProMP:
    """A ProMP: weight distribution N(mean, cov) over a basis, plus observation noise.

    mean (M*K,), cov (M*K, M*K), noise_var (M,): all read-only after construction.
    """

    def __init__(self, basis, mean, cov, noise_var, summary=None):
        self.basis = basis
        K = basis.n_features
        mean, cov, noise_var = (_frozen(mean).reshape(-1), _frozen(cov), _frozen(noise_var).reshape(-1))
        M = noise_var.shape[0]
        if mean.shape != (M * K,) or cov.shape != (M * K, M * K):
            raise TPProMPError(f'ProMP: with {M} dims and {K} basis functions expected mean ({M * K},) and cov '
                               f'({M * K}, {M * K}), got {mean.shape} and {cov.shape}')
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(cov)) and np.all(noise_var > 0)):
            raise CovarianceError('ProMP: parameters must be finite with positive noise variances')
        self.mean, self.cov, self.noise_var = mean, cov, noise_var
        self.summary = dict(summary or {})
        self._blocks = {}

    @property
    def n_dims(self):
        return self.noise_var.shape[0]

    @property
    def n_weights(self):
        return self.mean.shape[0]

    # -- learning ---------------------------------------------------------------
    @classmethod
    def fit(cls, trajectories, basis=None, learner='em', *, max_iter=100, tol=1e-4, ridge=1e-6,
            prior_jitter=1e-4, prior_dof=None, min_noise_var=1e-12):
        """Fit to trajectories [(phases (T_n,), values (T_n, M)), ...]; lengths may differ.

        learner 'em' (default): EM with the MAP prior, stopping when an
        iteration gains less than tol nats per observed scalar (sum_n T_n * M)
        or after max_iter iterations.  The remaining slow EM drift is in weight
        directions the data barely constrains (RBF and polynomial terms overlap),
        which move the predicted mean by well under a millimetre.
        learner 'ridge': per-demo ridge least squares, then the sample mean
        and covariance of the weights (plus prior_jitter * mean variance * I).
        """
        basis = basis or Basis()
        trajectories = _as_trajectories(trajectories)
        if len(trajectories) < 2:
            raise TPProMPError(f'need at least 2 demonstrations to learn a distribution, got {len(trajectories)}')
        stats = _Statistics(basis, trajectories)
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

        S0, v0, sigma0 = niw_prior(W, np.ones(N), M, K, prior_jitter, prior_dof)
        mean, cov, noise_var, history, converged = _em(stats, mean, sigma0, noise_var, S0, v0, np.ones(N),
                                                       max_iter, tol, min_noise_var)
        summary = {'learner': 'em', 'n_demos': N, 'n_iter': len(history), 'converged': converged,
                   'objective': history}
        return cls(basis, mean, cov, noise_var, summary)

    # -- distribution over trajectories -------------------------------------------
    def _packed_blocks(self, block):
        """The diagonal blocks of cov for groups of `block` dims, packed for one matrix product.

        psi^T S_de psi = sum_{k<=l} psi_k psi_l (S_de + S_de^T)_kl (halved on k = l), so
        each block (r, d<=e) becomes one column over the K (K + 1) / 2 pairs k <= l.
        Returns (k, l, d, e, packed (P, R * npairs)): the pairs k <= l and d <= e, and the columns.
        """
        if block not in self._blocks:
            k, l, d, e, upper, lower = _packing(self.n_dims, self.basis.n_features, block)
            flat = self.cov.reshape(-1)
            self._blocks[block] = (k, l, d, e, 0.5 * (flat[upper] + flat[lower]) * (1 + (k != l))[:, None])
        return self._blocks[block]

    def marginal(self, phases, block=None):
        """Mean (T, M) and covariance of y at each phase, including observation noise.

        block=None: full covariance (T, M, M).  block=b: only the diagonal
        b x b blocks, (T, M // b, b, b) -- e.g. one block per task frame.
        """
        psi = self.basis(phases)                                               # (T, K)
        M, K = self.n_dims, self.basis.n_features
        b = M if block is None else block
        R = M // b
        mean = psi @ self.mean.reshape(M, K).T                                 # (T, M)
        k, l, d, e, packed = self._packed_blocks(b)
        upper = ((psi[:, k] * psi[:, l]) @ packed).reshape(len(psi), R, len(d))  # psi^T S_de psi, d <= e
        cov = np.empty((len(psi), R, b, b))
        cov[:, :, d, e] = upper
        cov[:, :, e, d] = upper
        cov[:, :, np.arange(b), np.arange(b)] += self.noise_var.reshape(R, b)
        return (mean, cov[:, 0]) if block is None else (mean, cov)

    def sample(self, phases, n_samples, rng=None, noise=True):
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

    def log_likelihood(self, trajectories):
        """log p(y_n | mean, cov, noise_var) of each trajectory, weights integrated out."""
        trajectories = _as_trajectories(trajectories)
        if trajectories[0][1].shape[1] != self.n_dims:
            raise TPProMPError(f'trajectories have {trajectories[0][1].shape[1]} dims, the ProMP {self.n_dims}')
        return _posterior(_Statistics(self.basis, trajectories), self.mean, self.cov, self.noise_var)[2]

    # -- conditioning ---------------------------------------------------------------
    def condition(self, phases, values, covs, observed=None, return_log_evidence=False):
        """Condition the weights on y(z_v) = values[v] +- covs[v] (Paraschos et al. 2013, eq. 10-11).

        phases (V,), values (V, M), covs (V, M, M); observed (V, M) bool marks
        the components each via-point constrains (default: all).  Returns a new
        ProMP (this one is unchanged) and, if asked, the log evidence
        log N(values; H mean, H cov H^T + covs) of the via-points under this ProMP.
        """
        z = check_phases(phases, 'via-point phases')
        V, M, K = z.shape[0], self.n_dims, self.basis.n_features
        values = np.asarray(values, dtype=float).reshape(V, M)
        covs = np.asarray(covs, dtype=float).reshape(V, M, M)
        observed = np.ones((V, M), bool) if observed is None else np.asarray(observed, bool).reshape(V, M)
        psi = self.basis(z)                                                    # (V, K)
        HS = (psi @ self.cov.reshape(M, K, -1)).transpose(1, 0, 2)[observed]   # (n_obs, p) = H cov
        HSH = np.einsum('jmk,vk->jvm', HS.reshape(-1, M, K), psi)[:, observed]     # (n_obs, n_obs)
        y_mean = (psi @ self.mean.reshape(M, K).T)[observed]
        obs_cov = np.zeros_like(HSH)
        start = 0
        for v in range(V):
            sel = observed[v]
            n = int(sel.sum())
            obs_cov[start:start + n, start:start + n] = covs[v][np.ix_(sel, sel)]
            start += n
        try:
            L = np.linalg.cholesky(HSH + obs_cov)
        except np.linalg.LinAlgError:
            raise CovarianceError('via-point covariance makes the conditioning singular') from None
        # With H cov H^T + C = L L^T and Y = L^-1 H cov, the gain update is Y^T Y: symmetric by construction.
        Y = solve_triangular(L, HS, lower=True, check_finite=False)
        innovation = solve_triangular(L, values[observed] - y_mean, lower=True, check_finite=False)
        mean = self.mean + Y.T @ innovation
        cov = self.cov - Y.T @ Y
        cov.setflags(write=False)                                              # ours alone: no defensive copy
        conditioned = ProMP(self.basis, mean, cov, self.noise_var, self.summary)
        if not return_log_evidence:
            return conditioned
        log_evidence = -0.5 * (innovation @ innovation + len(innovation) * LOG_2PI) - np.log(np.diag(L)).sum()
        return conditioned, float(log_evidence)
