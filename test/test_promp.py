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

"""Basis and ProMP: every structured computation checked against the dense textbook formula."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.errors import CovarianceError, PhaseError, TPProMPError
from tp_promp_ros.core.promp import CHECK_PHASES, marginals_at, posterior, ProMP, Statistics


def random_promp(rng, M=2, basis=None):
    basis = basis or Basis(n_rbf=4, poly_order=1)
    p = M * basis.n_features
    A = rng.standard_normal((p, p)) * 0.1
    return ProMP(
        basis, rng.standard_normal(p), A @ A.T + 0.01 * np.eye(p), rng.uniform(0.01, 0.05, M)
    )


def draw(pm, z, n, rng):
    """Draw n trajectories (n, T, M): weights w ~ N(mean, cov), then Phi w + noise."""
    M, K = pm.n_dims, pm.basis.n_features
    w = pm.mean + rng.standard_normal((n, pm.n_weights)) @ np.linalg.cholesky(pm.cov).T
    y = np.einsum('nmk,tk->ntm', w.reshape(n, M, K), pm.basis(z))
    return y + rng.standard_normal(y.shape) * np.sqrt(pm.noise_var)


def dense_phi(basis, z, M):
    """Dense observation matrix for y stacked dimension-major, (T*M, M*K)."""
    return np.kron(np.eye(M), basis(z))


def test_basis_shape_values_and_polynomial_terms():
    b = Basis(n_rbf=21, poly_order=3)
    z = np.linspace(0, 1, 11)
    psi = b(z)
    assert psi.shape == (11, 25) and b.n_features == 25
    np.testing.assert_allclose(psi[:, 21:], z[:, None] ** np.arange(4))
    assert psi[0, 0] == 1.0 and psi[-1, 20] == 1.0  # a bump centred at each end
    np.testing.assert_allclose(b.width, 1 / 20)
    assert Basis(n_rbf=5, poly_order=-1)(z).shape == (11, 5)
    assert Basis.from_dict(b.to_dict()) == b


@pytest.mark.parametrize(
    'kwargs',
    [dict(poly_order=4), dict(poly_order=-2), dict(width=0.0), dict(n_rbf=0, poly_order=-1)],
)
def test_basis_rejects_bad_parameters(kwargs):
    with pytest.raises(TPProMPError, match='basis'):
        Basis(**kwargs)


@pytest.mark.parametrize('z', [[-0.01, 0.5], [0.5, 1.2], [np.nan]])
def test_phases_outside_unit_interval_raise(z):
    with pytest.raises(PhaseError):
        Basis()(z)


def test_marginal_matches_dense_formula_and_blocks_are_its_diagonal():
    rng = np.random.default_rng(0)
    pm = random_promp(rng, M=4)
    z = np.array([0.0, 0.3, 0.77, 1.0])
    mean, cov = pm.marginal(z)
    for t, zt in enumerate(z):
        phi = dense_phi(pm.basis, [zt], 4)
        np.testing.assert_allclose(mean[t], phi @ pm.mean, atol=1e-12)
        np.testing.assert_allclose(
            cov[t], phi @ pm.cov @ phi.T + np.diag(pm.noise_var), atol=1e-12
        )
    _, blocks = pm.marginal(z, block=2)
    assert blocks.shape == (4, 2, 2, 2)
    np.testing.assert_allclose(blocks[:, 1], cov[:, 2:, 2:], atol=1e-14)


def test_stacked_marginals_are_each_promps_dense_formula():
    """marginals_at: the K (K + 1) / 2 feature pairs of several ProMPs in one product."""
    rng = np.random.default_rng(3)
    basis = Basis(n_rbf=9, poly_order=2)
    promps = [random_promp(rng, M=6, basis=basis) for _ in range(3)]
    z = np.linspace(0.0, 1.0, 23)
    for block in (None, 3):
        means, covs = marginals_at(promps, basis(z), block)
        for pm, mean, cov in zip(promps, means, covs):
            for t, zt in enumerate(z):
                phi = dense_phi(basis, [zt], 6)
                dense = phi @ pm.cov @ phi.T + np.diag(pm.noise_var)
                np.testing.assert_allclose(mean[t], phi @ pm.mean, rtol=1e-10, atol=1e-12)
                want = dense if block is None else np.array([dense[:3, :3], dense[3:, 3:]])
                np.testing.assert_allclose(cov[t], want, rtol=1e-10, atol=1e-12)
            np.testing.assert_array_equal(cov, np.swapaxes(cov, -1, -2))  # mirrored
            one = pm.marginal(z, block)
            np.testing.assert_allclose(mean, one[0], rtol=1e-12)
            np.testing.assert_allclose(cov, one[1], rtol=1e-12, atol=1e-14)


def test_log_likelihood_matches_dense_gaussian():
    rng = np.random.default_rng(1)
    pm = random_promp(rng, M=2)
    trajs = []
    for T in (7, 9, 12):
        z = np.sort(np.concatenate([[0, 1], rng.uniform(0, 1, T - 2)]))
        trajs.append((z, rng.standard_normal((T, 2))))
    ll = posterior(Statistics(pm.basis, trajs), pm.mean, pm.cov, pm.noise_var).loglik
    for (z, y), got in zip(trajs, ll):
        phi = dense_phi(pm.basis, z, 2)
        C = phi @ pm.cov @ phi.T + np.kron(np.diag(pm.noise_var), np.eye(len(z)))
        want = multivariate_normal(phi @ pm.mean, C).logpdf(y.T.reshape(-1))
        assert got == pytest.approx(want, rel=1e-10)


def test_conditioning_matches_dense_formula_with_partial_observation():
    rng = np.random.default_rng(2)
    pm = random_promp(rng, M=3)
    z = np.array([0.2, 0.9])
    values = rng.standard_normal((2, 3))
    covs = np.stack([0.01 * np.eye(3), np.diag([0.02, 0.03, 0.04])])
    observed = np.array([[True, True, True], [True, False, True]])
    got = pm.condition(z, values, covs, observed)
    H = np.concatenate([dense_phi(pm.basis, [z[v]], 3)[observed[v]] for v in range(2)])
    C = np.zeros((5, 5))
    C[:3, :3] = covs[0]
    C[3:, 3:] = covs[1][np.ix_(observed[1], observed[1])]
    gain = pm.cov @ H.T @ np.linalg.inv(H @ pm.cov @ H.T + C)
    np.testing.assert_allclose(
        got.mean, pm.mean + gain @ (values[observed] - H @ pm.mean), atol=1e-10
    )
    np.testing.assert_allclose(got.cov, pm.cov - gain @ H @ pm.cov, atol=1e-10)
    assert np.array_equal(got.cov, got.cov.T)
    assert got is not pm and not np.array_equal(got.mean, pm.mean)


def test_conditioned_marginal_and_chained_conditioning_match_the_dense_covariance():
    """
    Conditioned marginals and chained conditioning match the dense covariance.

    Its marginals, a second conditioning and its cov must equal the dense results (one joint
    Kalman update with both via-points).
    """
    rng = np.random.default_rng(12)
    pm = random_promp(rng, M=3)
    z = np.array([0.0, 0.3, 0.55, 1.0])
    v1, v2 = rng.standard_normal((1, 3)), rng.standard_normal((1, 3))
    c1, c2 = 0.01 * np.eye(3)[None], np.diag([0.02, 0.01, 0.03])[None]
    before = pm.marginal(z)[1]
    once = pm.condition([0.2], v1, c1)
    twice = once.condition([0.7], v2, c2)
    H = np.concatenate([dense_phi(pm.basis, [0.2], 3), dense_phi(pm.basis, [0.7], 3)])
    C = np.zeros((6, 6))
    C[:3, :3], C[3:, 3:] = c1[0], c2[0]
    gain = pm.cov @ H.T @ np.linalg.inv(H @ pm.cov @ H.T + C)
    want = ProMP(pm.basis, pm.mean + gain @ (np.concatenate([v1[0], v2[0]]) - H @ pm.mean),
                 pm.cov - gain @ H @ pm.cov, pm.noise_var)
    for got, ref in (
        (twice.marginal(z), want.marginal(z)),
        (twice.marginal(z, block=1), want.marginal(z, block=1)),
    ):
        np.testing.assert_allclose(got[0], ref[0], atol=1e-10)
        np.testing.assert_allclose(got[1], ref[1], atol=1e-10)
    np.testing.assert_allclose(twice.cov, want.cov, atol=1e-10)
    assert np.array_equal(twice.cov, twice.cov.T) and not twice.cov.flags.writeable
    np.testing.assert_array_equal(pm.marginal(z)[1], before)  # the original is unchanged


def test_conditioning_that_is_not_positive_definite_raises():
    rng = np.random.default_rng(3)
    pm = random_promp(rng, M=1, basis=Basis(n_rbf=2, poly_order=-1))
    with pytest.raises(CovarianceError, match='singular'):
        pm.condition([0.5], [[0.0]], -100.0 * np.ones((1, 1, 1)))


def sample_trajectories(pm, rng, n, lengths=(40, 80)):
    trajs = []
    for _ in range(n):
        z = np.linspace(0, 1, rng.integers(*lengths))
        trajs.append((z, draw(pm, z, 1, rng)[0]))
    return trajs


def test_em_objective_never_decreases():
    for seed in range(4):
        rng = np.random.default_rng(seed)
        pm = random_promp(rng, M=3, basis=Basis(n_rbf=8, poly_order=3))
        fit = ProMP.fit(sample_trajectories(pm, rng, 6), pm.basis, max_iter=40, tol=0.0)
        steps = np.diff(fit.summary['objective'])
        assert len(steps) == 39
        assert steps.min() >= -1e-9 * abs(fit.summary['objective'][-1])


def dense_ecme(trajs, basis, iterations, ridge=1e-6, prior_jitter=1e-4):
    """
    Run the textbook MAP-ECME iteration.

    Dense (T M) x (M K) observation matrices and explicit inverses.
    """
    from tp_promp_ros.core.promp import niw_prior
    M, K = trajs[0][1].shape[1], basis.n_features
    p = M * K
    phis = [dense_phi(basis, z, M) for z, _ in trajs]
    ys = [y.T.reshape(-1) for _, y in trajs]  # dimension-major, like Phi
    W = np.array([np.linalg.solve(phi.T @ phi + ridge * len(z) * np.eye(p), phi.T @ y)
                  for phi, (z, _), y in zip(phis, trajs, ys)])
    T = sum(len(z) for z, _ in trajs)
    noise = np.array(
        [
            sum(((y - phi @ w).reshape(M, -1)[m] ** 2).sum() for phi, y, w in zip(phis, ys, W)) / T
            for m in range(M)
        ]
    )
    S0, v0, cov = niw_prior(W, np.ones(len(W)), M, K, prior_jitter)
    mean = W.mean(axis=0)
    for _ in range(iterations):
        Rinv = [np.kron(np.diag(1 / noise), np.eye(len(z))) for z, _ in trajs]
        Cinv = [np.linalg.inv(phi @ cov @ phi.T + np.linalg.inv(r)) for phi, r in zip(phis, Rinv)]
        A = sum(phi.T @ c @ phi for phi, c in zip(phis, Cinv))
        b = sum(phi.T @ c @ (y - phi @ mean) for phi, c, y in zip(phis, Cinv, ys))
        mean = mean + np.linalg.pinv(A, rcond=1e-12) @ b  # exact maximiser over the mean
        S = [np.linalg.inv(np.linalg.inv(cov) + phi.T @ r @ phi) for phi, r in zip(phis, Rinv)]
        m = [
            s @ (phi.T @ r @ y + np.linalg.solve(cov, mean))
            for s, phi, r, y in zip(S, phis, Rinv, ys)
        ]
        cov = (S0 + sum(np.outer(mi - mean, mi - mean) + s for mi, s in zip(m, S))) / (
            v0 + p + 1 + len(W)
        )
        noise = np.array(
            [
                sum(
                    ((y - phi @ mi).reshape(M, -1)[m_] ** 2).sum()
                    + np.trace(phi.reshape(M, -1, p)[m_] @ s @ phi.reshape(M, -1, p)[m_].T)
                    for phi, y, mi, s in zip(phis, ys, m, S)
                )
                / T
                for m_ in range(M)
            ]
        )
    return ProMP(basis, mean, 0.5 * (cov + cov.T), noise)


@pytest.mark.parametrize('lengths', [(30, 41, 52, 35), (6, 6, 6, 6)])
def test_em_iterations_equal_the_dense_textbook_formulas(lengths):
    """
    EM iterations equal the dense textbook formulas.

    Each ECME iteration (MAP mean by exact maximisation, then the EM update of cov and noise)
    equals the dense formulas to 1e-8 m of prediction; with K > T at shared phases the unreached
    weight directions keep their starting value (pinv's minimum-norm step).
    """
    rng = np.random.default_rng(8)
    basis = Basis(n_rbf=6, poly_order=1)
    true = random_promp(rng, M=2, basis=basis)
    trajs = [
        (np.linspace(0, 1, T) ** 1.1, draw(true, np.linspace(0, 1, T) ** 1.1, 1, rng)[0])
        for T in lengths
    ]
    z = np.linspace(0, 1, 60)
    for k in (1, 3):
        fast = ProMP.fit(trajs, basis, max_iter=k, tol=0.0)
        dense = dense_ecme(trajs, basis, k)
        assert fast.summary['n_iter'] == k and not fast.summary['converged']
        for got, want in zip(fast.marginal(z), dense.marginal(z)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-8)


def test_em_stops_where_500_iterations_would_end():
    """
    EM stops where 500 iterations would end.

    The stopping rule's prediction equals the one after 500 iterations to within tol, on demos
    shorter than the basis (23 samples, K = 25, shared phases), on long ones and on 20 - 30
    samples at phases of each demo's own.
    """
    rng = np.random.default_rng(9)
    basis = Basis()
    true = random_promp(rng, M=3, basis=basis)
    tol = 1e-5
    for T, n in ((23, 6), (400, 5), (None, 6)):
        # None: 20 - 30 samples, every demo at phases of its own (recordings of their own lengths)
        zs = [np.linspace(0, 1, T or rng.integers(20, 31)) for _ in range(n)]
        trajs = [(z, 0.1 * draw(true, z, 1, rng)[0]) for z in zs]
        fit = ProMP.fit(trajs, basis, tol=tol)
        long = ProMP.fit(trajs, basis, max_iter=500, tol=0.0)
        assert fit.summary['converged'] and fit.summary['n_iter'] <= 10
        (m1, c1), (m2, c2) = fit.marginal(CHECK_PHASES), long.marginal(CHECK_PHASES)
        assert np.abs(m1 - m2).max() < tol
        sd1, sd2 = (np.sqrt(np.einsum('tii->ti', c)) for c in (c1, c2))
        assert np.abs(sd1 - sd2).max() < tol


def test_warm_start_from_a_superset_fit():
    """
    Leave-one-out folds started from the full fit.

    They give the same model as a cold start, within tol.
    """
    rng = np.random.default_rng(10)
    basis = Basis(n_rbf=8, poly_order=3)
    true = random_promp(rng, M=3, basis=basis)
    z = np.linspace(0, 1, 30)
    trajs = [(z, draw(true, z, 1, rng)[0]) for _ in range(7)]
    full = ProMP.fit(trajs, basis)
    for left_out in range(3):
        fold = trajs[:left_out] + trajs[left_out + 1:]
        warm, cold = ProMP.fit(fold, basis, init=full), ProMP.fit(fold, basis)
        assert warm.summary['converged']
        (mw, cw), (mc, cc) = warm.marginal(CHECK_PHASES), cold.marginal(CHECK_PHASES)
        assert np.abs(mw - mc).max() < 2e-5
        assert (
            np.abs(np.sqrt(np.einsum('tii->ti', cw)) - np.sqrt(np.einsum('tii->ti', cc))).max()
            < 2e-5
        )
    # a warm start at the answer has nothing left to do
    again = ProMP.fit(trajs, basis, init=full)
    assert again.summary['prediction_change'][0] < 1e-5


def test_warm_start_and_tol_reject_bad_values():
    basis = Basis(n_rbf=3)
    z = np.linspace(0, 1, 10)
    trajs = [(z, np.sin(z)[:, None] * [1, 2] + k) for k in range(3)]
    other = ProMP.fit(trajs, Basis(n_rbf=4))
    with pytest.raises(
        TPProMPError, match='init: expected a ProMP on Basis.n_rbf=3.* with 2 dims.*n_rbf=4'
    ):
        ProMP.fit(trajs, basis, init=other)
    with pytest.raises(TPProMPError, match='init: .*got dict'):
        ProMP.fit(trajs, basis, init={'mean': 0})
    with pytest.raises(TPProMPError, match='tol must be'):
        ProMP.fit(trajs, basis, tol=-1.0)


def test_em_recovers_the_generating_distribution():
    rng = np.random.default_rng(5)
    basis = Basis(n_rbf=6, poly_order=1)
    true = random_promp(rng, M=2, basis=basis)
    n = 300
    fit = ProMP.fit(sample_trajectories(true, rng, n), basis)
    z = np.linspace(0, 1, 50)
    m_true, c_true = true.marginal(z)
    m_fit, c_fit = fit.marginal(z)
    sd_true = np.sqrt(np.einsum('tii->ti', c_true))
    sd_fit = np.sqrt(np.einsum('tii->ti', c_fit))
    assert (np.abs(m_fit - m_true) / sd_true).max() < 4 / np.sqrt(n)  # within 4 standard errors
    assert 0.8 < (sd_fit / sd_true).min() and (sd_fit / sd_true).max() < 1.2
    np.testing.assert_allclose(np.sqrt(fit.noise_var), np.sqrt(true.noise_var), rtol=0.05)
    assert fit.summary['converged']


def test_sampling_matches_the_marginal():
    rng = np.random.default_rng(6)
    pm = random_promp(rng, M=2)
    z = np.array([0.1, 0.6])
    y = draw(pm, z, 20000, rng)
    mean, cov = pm.marginal(z)
    sd = np.sqrt(np.einsum('tii->ti', cov))
    assert np.abs(y.mean(axis=0) - mean).max() < 5 * sd.max() / np.sqrt(20000)
    np.testing.assert_allclose(np.cov(y[:, 1].T), cov[1], atol=0.05 * sd.max() ** 2)


def test_ridge_learner_gives_sample_statistics():
    rng = np.random.default_rng(7)
    pm = random_promp(rng, M=2)
    trajs = sample_trajectories(pm, rng, 5)
    fit = ProMP.fit(trajs, pm.basis, learner='ridge', ridge=1e-6, prior_jitter=1e-4)
    K = pm.basis.n_features
    W = []
    for z, y in trajs:
        psi = pm.basis(z)
        W.append(np.linalg.solve(psi.T @ psi + 1e-6 * len(z) * np.eye(K), psi.T @ y).T.reshape(-1))
    W = np.array(W)
    sample_cov = np.cov(W.T)
    jitter = 1e-4 * np.trace(sample_cov) / W.shape[1]
    assert fit.summary['learner'] == 'ridge'
    np.testing.assert_allclose(fit.mean, W.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(fit.cov, sample_cov + jitter * np.eye(W.shape[1]), atol=1e-9)


def test_fit_rejects_bad_input():
    basis = Basis(n_rbf=3)
    z = np.linspace(0, 1, 10)
    with pytest.raises(TPProMPError, match='at least 2'):
        ProMP.fit([(z, np.zeros((10, 2)))], basis)
    with pytest.raises(TPProMPError, match='differ in dimension'):
        ProMP.fit([(z, np.zeros((10, 2))), (z, np.zeros((10, 3)))], basis)
    with pytest.raises(TPProMPError, match="'em' or 'ridge'"):
        ProMP.fit([(z, np.zeros((10, 2)))] * 2, basis, learner='gmm')
    # the regularisers, by ProMP and by the mixture (were a raw LinAlgError, a CovarianceError
    # naming the weight covariance, or accepted: a negative ridge)
    from tp_promp_ros.core.mixture import fit_mixture

    demos = [(z, np.c_[z, z ** 2] + 0.01 * k) for k in range(4)]
    for options, message in (({'prior_jitter': 0.0}, 'prior_jitter must be a finite number > 0, '
                                                     'got 0.0'),
                             ({'prior_jitter': -1e-4}, r'prior_jitter .* got -0.0001'),
                             ({'prior_jitter': 'x'}, "prior_jitter .* got 'x'"),
                             ({'ridge': -1.0}, 'ridge must be a finite number >= 0, got -1.0'),
                             ({'ridge': np.nan}, r'ridge .* got nan')):
        for fit in (lambda: ProMP.fit(demos, basis, **options),
                    lambda: fit_mixture(demos, basis, 2, **options)):
            with pytest.raises(TPProMPError, match=message):
                fit()


def dense_update(pm, z, values, covs, observed):
    """Conditioned (mean, cov) and log N(values; H mean, H cov H^T + C), all dense."""
    H = np.concatenate([np.kron(np.eye(pm.n_dims), rbf_poly(pm.basis, [zv]))[o]
                        for zv, o in zip(z, observed)])
    blocks = [c[np.ix_(o, o)] for c, o in zip(covs, observed)]
    C = np.zeros((len(H), len(H)))
    start = 0
    for block in blocks:
        C[start:start + len(block), start:start + len(block)] = block
        start += len(block)
    S = H @ pm.cov @ H.T + C
    gain = pm.cov @ H.T @ np.linalg.inv(S)
    y = np.concatenate([v[o] for v, o in zip(values, observed)])
    evidence = multivariate_normal(H @ pm.mean, S).logpdf(y)
    return pm.mean + gain @ (y - H @ pm.mean), pm.cov - gain @ H @ pm.cov, evidence


def test_conditioning_follows_phases_masks_and_values():
    rng = np.random.default_rng(4)
    pm = random_promp(rng, M=3, basis=Basis(n_rbf=6, poly_order=1))
    z = np.array([0.25, 0.8])
    masks = [
        np.ones((2, 3), bool),
        np.array([[True, False, True], [False, True, True]]),
        np.array([[True, True, True], [True, False, False]]),
        np.ones((2, 3), bool),
    ]
    for i, observed in enumerate(masks + masks[:2]):
        if i == len(masks):
            z[1] = 0.6  # the same array at other phases
        values = rng.standard_normal((2, 3))
        A = rng.standard_normal((2, 3, 3)) * 0.1
        covs = A @ np.swapaxes(A, 1, 2) + 0.01 * np.eye(3)
        got = pm.condition(z, values, covs, observed)
        evidence = pm.via_point_update(z, values, covs, observed).log_evidence
        mean, cov, want = dense_update(pm, z, values, covs, observed)
        np.testing.assert_allclose(got.mean, mean, atol=1e-10)
        np.testing.assert_allclose(got.cov, cov, atol=1e-10)
        assert evidence == pytest.approx(want, rel=1e-10)


def test_conditioning_a_conditioned_promp_uses_its_own_covariance():
    rng = np.random.default_rng(5)
    pm = random_promp(rng, M=3, basis=Basis(n_rbf=6, poly_order=1))
    once = pm.condition([0.4], rng.standard_normal((1, 3)), 0.01 * np.eye(3)[None])
    dense_once = ProMP(pm.basis, once.mean, once.cov, once.noise_var)
    for zv in (0.4, 0.7, 0.4):  # at the first via-point's phase, another, and again
        values = rng.standard_normal((1, 3))
        covs = np.diag([0.02, 0.01, 0.03])[None]
        got = once.condition([zv], values, covs)
        evidence = once.via_point_update([zv], values, covs).log_evidence
        mean, cov, want = dense_update(dense_once, [zv], values, covs, np.ones((1, 3), bool))
        np.testing.assert_allclose(got.mean, mean, atol=1e-10)
        np.testing.assert_allclose(got.cov, cov, atol=1e-10)
        np.testing.assert_allclose(got.marginal([0.1, 0.4, 0.7])[1],
                                   ProMP(pm.basis, mean, cov, pm.noise_var).marginal(
                                       [0.1, 0.4, 0.7])[1], atol=1e-10)
        assert evidence == pytest.approx(want, rel=1e-10)


def rbf_poly(basis, z):
    """psi(z) as the basis is defined: the Gaussian bumps, then 1, z, ..., z^poly_order."""
    z = np.asarray(z, dtype=float)
    rbf = np.exp(-0.5 * ((z[:, None] - basis.centres) / basis.width) ** 2)
    return np.hstack([rbf] + [z[:, None] ** j for j in range(basis.poly_order + 1)])


def test_basis_values_follow_the_phase_values_not_the_array():
    basis = Basis(n_rbf=5, poly_order=2)
    z = np.linspace(0, 1, 7)
    first = basis(z)
    np.testing.assert_allclose(first, rbf_poly(basis, z), rtol=1e-15)
    z[3] = 0.9
    np.testing.assert_array_equal(basis(z), basis(z.copy()))
    assert not np.array_equal(basis(z), first)
    np.testing.assert_array_equal(basis(z.tolist()), basis(z))
    np.testing.assert_array_equal(basis(z.astype('>f8')), basis(z))
    for bad, match in ((np.nan, 'not finite'), (1.01, r'\[0, 1\]')):
        z[3] = bad
        with pytest.raises(PhaseError, match=match):
            basis(z)
    with pytest.raises(PhaseError, match='1-D'):
        basis(np.linspace(0, 1, 7)[:, None])
    with pytest.raises(PhaseError, match='via-point phases'):
        basis([2.0], 'via-point phases')


@pytest.mark.parametrize('flat', [False, True])
def test_em_on_identical_demos_gives_a_model_of_that_demo(flat):
    # Zero spread: the prior's variance floor is relative to the weights (an absolute 1e-16
    # left the ECME mean step's normal equations singular for 100 m-scale weights).
    t = np.linspace(0, 1, 100)
    y = 100.0 * (np.ones((100, 3)) if flat else np.stack([np.sin(3 * t + k) for k in range(3)], 1))
    promp = ProMP.fit([(t, y)] * 5, basis=Basis(n_rbf=21))
    mean, cov = promp.marginal(t)
    # within the basis' approximation error of the demo (0.012 m for the sine), and as sure
    np.testing.assert_allclose(mean, y, atol=0.05)
    assert np.sqrt(np.diagonal(cov, axis1=1, axis2=2)).max() < 0.01
    assert np.linalg.eigvalsh(promp.cov).min() > 0


@pytest.mark.parametrize('n', [300, 257, 127])
def test_spd_inverse_by_halves_equals_potrf_potri(n):
    """
    The block inverse (fast path) equals the single factorisation (the reference).

    On sizes that split unevenly, twice, or not at all; not positive definite is refused the
    same way.
    """
    from tp_promp_ros.core.spd import spd_inverse, spd_inverse_by_halves
    rng = np.random.default_rng(n)
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    # condition number 1e6, as EM's weight covariances and posterior precisions (1e5 - 1e6)
    A = (Q * np.logspace(-1, 5, n)) @ Q.T
    A = 0.5 * (A + A.T)
    want, want_logdet = spd_inverse(A.copy(), 'A')
    got, got_logdet = spd_inverse_by_halves(A, 'A')
    # both within rounding (condition number x eps = 2e-10 of the inverse's scale) of A^-1
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-8 * np.abs(want).max())
    assert np.array_equal(got, got.T)
    # n log pivots, each within rounding: 1.7e-9 apart on an AVX-512 OpenBLAS, 1e-12 elsewhere
    assert got_logdet == pytest.approx(want_logdet, rel=0, abs=n * 1e6 * np.finfo(float).eps)
    A[-1, -1] = -1.0  # the last half's Schur complement is not positive definite
    with pytest.raises(CovarianceError, match='A: not positive definite'):
        spd_inverse_by_halves(A, 'A')


def own_phases_demos(seed):
    """Return (basis, 6 demos of 20 - 30 samples each at phases of its own, 12 dims, the rng)."""
    rng = np.random.default_rng(seed)
    basis = Basis()
    true = random_promp(rng, M=12, basis=basis)
    zs = [np.linspace(0, 1, rng.integers(20, 31)) ** 1.1 for _ in range(6)]
    return basis, [(z, 0.1 * draw(true, z, 1, rng)[0]) for z in zs], rng


def test_em_with_the_block_inverse_equals_em_with_potri(monkeypatch):
    """
    EM through the block inverse gives the fit the reference inverse gives.

    300 weights (split twice), every demo at phases of its own (one precision each), 10
    iterations.
    """
    from tp_promp_ros.core import promp as module
    basis, trajs, _ = own_phases_demos(12)
    fast = ProMP.fit(trajs, basis, max_iter=10, tol=0.0)
    from tp_promp_ros.core.spd import spd_inverse
    monkeypatch.setattr(module, 'spd_inverse_by_halves',
                        lambda A, what: spd_inverse(np.array(A), what))
    reference = ProMP.fit(trajs, basis, max_iter=10, tol=0.0)
    for got, want in zip(fast.marginal(CHECK_PHASES), reference.marginal(CHECK_PHASES)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.summary['objective'], reference.summary['objective'],
                               rtol=1e-12)


def test_low_rank_posteriors_equal_the_dense_inverses():
    """
    Woodbury on blocks + rank r equals inverting the (p, p) covariance and each precision.

    300 weights (12 dims x 25), rank 5, 3 precisions, one of them from fewer samples than basis
    functions (singular data blocks); a covariance that is not positive definite is refused.
    """
    from tp_promp_ros.core.spd import low_rank_posteriors, spd_inverse
    rng = np.random.default_rng(3)
    M, K, r = 12, 25, 5
    p, idx = M * K, np.arange(M)
    X = rng.standard_normal((M, K, 2 * K))
    blocks = 1e-4 * (X @ np.swapaxes(X, 1, 2) / K + 1e-2 * np.eye(K))  # prior-like blocks
    D = 0.1 * rng.standard_normal((p, r))  # the demos' spread, far above the blocks
    Y = rng.standard_normal((3, K, 30))
    Y[2, :, 20:] = 0.0  # 20 samples for 25 basis functions
    H = 1e4 * (Y @ np.swapaxes(Y, 1, 2))[:, None] / rng.uniform(1, 2, (1, M, 1, 1))
    C = D @ D.T
    C.reshape(M, K, M, K)[idx, :, idx, :] += blocks
    C_inv, logdet_C, S, logdet_P = low_rank_posteriors(blocks, D, H)
    want, want_logdet = spd_inverse(C.copy(), 'C')
    np.testing.assert_allclose(C_inv, want, rtol=0, atol=1e-11 * np.abs(want).max())
    assert logdet_C == pytest.approx(want_logdet, rel=1e-13)
    for g in range(3):
        P = want.copy()
        P.reshape(M, K, M, K)[idx, :, idx, :] += H[g]
        S_want, logdet_want = spd_inverse(P, 'P')
        np.testing.assert_allclose(S[g], S_want, rtol=0, atol=1e-11 * np.abs(S_want).max())
        assert np.array_equal(S[g], S[g].T)
        assert logdet_P[g] == pytest.approx(logdet_want, rel=1e-13)
    blocks[3, 0, 0] = -1.0
    with pytest.raises(CovarianceError, match='weight covariance: not positive definite'):
        low_rank_posteriors(blocks, D, H)


@pytest.mark.parametrize('shared', [False, True])
def test_em_by_woodbury_equals_em_by_inverses(monkeypatch, shared):
    """
    EM whose second E-step goes by Woodbury gives the fit of EM inverting every precision.

    300 weights, 6 demos (rank 6 after the first, block-diagonal iteration), each at phases
    of its own or all at the same phases (20 for 25 basis functions: directions no phase
    reaches, where the objective's log determinants are ill-conditioned: there the reference's
    own two inverses, by halves and potri, differ by 5e-9 of it); 10 iterations.
    """
    from tp_promp_ros.core import promp as module
    basis, trajs, _ = own_phases_demos(12)
    if shared:
        z = min((z for z, _ in trajs), key=len)
        trajs = [(z, y[:len(z)]) for _, y in trajs]
    assert module.low_rank_pays(300, 6)
    fast = ProMP.fit(trajs, basis, max_iter=10, tol=0.0)
    monkeypatch.setattr(module, 'low_rank_pays', lambda p, r: False)
    reference = ProMP.fit(trajs, basis, max_iter=10, tol=0.0)
    for got, want in zip(fast.marginal(CHECK_PHASES), reference.marginal(CHECK_PHASES)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.summary['objective'], reference.summary['objective'],
                               rtol=1e-8 if shared else 1e-12)


def test_mean_step_equals_the_dense_normal_equations():
    """
    The ECME mean step equals (sum_n S_n H_n) delta = sum_n S_n e_n formed densely.

    Full covariance, every demo at phases of its own, 300 weights: H_n = diag(1 / noise_var)
    kron G_n as a dense matrix, e_n = Phi_n^T R^-1 (y_n - Phi_n mean) from the statistics; the
    basis' two directions no phase reaches (the polynomial terms, nearly spanned by the RBFs)
    get the scale of the rest and a zero step.
    """
    from tp_promp_ros.core.promp import _mean_step, _null_directions, NULL_RTOL
    basis, trajs, rng = own_phases_demos(5)
    fit = ProMP.fit(trajs, basis, max_iter=2, tol=0.0)
    stats = Statistics(basis, trajs)
    mean, noise = fit.mean + 0.01 * rng.standard_normal(fit.n_weights), fit.noise_var
    post = posterior(stats, mean, fit.cov, noise)
    weights = rng.uniform(0.5, 1.5, len(trajs))
    H = [np.kron(np.diag(1 / noise), G) for G in stats.G]
    e = [(B / noise).T.reshape(-1) - h @ mean for B, h in zip(stats.B, H)]
    S = post.S[post.group]
    SH = sum(w * s @ h for w, s, h in zip(weights, S, H))
    lam, U = np.linalg.eigh(np.tensordot(weights, stats.G, 1))
    null = U[:, lam <= NULL_RTOL * lam.max()]
    assert null.shape[1] == 2
    flat = _null_directions(stats, weights)
    np.testing.assert_allclose(flat, weights.sum() * null @ null.T, rtol=0, atol=1e-12)
    SH += weights.sum() * np.kron(np.eye(12), null @ null.T)
    want = np.linalg.solve(SH, sum(w * s @ e_n for w, s, e_n in zip(weights, S, e)))
    got = _mean_step(stats, post, mean, noise, weights, flat)
    # a solve of condition 1e5 - 1e6 either way: within 1.4e-10 of its scale on an AVX-512
    # OpenBLAS (its kernels round differently), 1e-10 elsewhere
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-8 * np.abs(want).max())
