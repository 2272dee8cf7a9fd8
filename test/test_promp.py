"""Basis and ProMP: every structured computation checked against the dense textbook formula."""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.errors import CovarianceError, PhaseError, TPProMPError
from tp_promp_ros.core.promp import ProMP


def random_promp(rng, M=2, basis=None):
    basis = basis or Basis(n_rbf=4, poly_order=1)
    p = M * basis.n_features
    A = rng.standard_normal((p, p)) * 0.1
    return ProMP(basis, rng.standard_normal(p), A @ A.T + 0.01 * np.eye(p), rng.uniform(0.01, 0.05, M))


def dense_phi(basis, z, M):
    """Dense observation matrix for y stacked dimension-major, (T*M, M*K)."""
    return np.kron(np.eye(M), basis(z))


def test_basis_shape_values_and_polynomial_terms():
    b = Basis(n_rbf=21, poly_order=3)
    z = np.linspace(0, 1, 11)
    psi = b(z)
    assert psi.shape == (11, 25) and b.n_features == 25
    np.testing.assert_allclose(psi[:, 21:], z[:, None] ** np.arange(4))
    assert psi[0, 0] == 1.0 and psi[-1, 20] == 1.0                           # a bump centred at each end
    np.testing.assert_allclose(b.width, 1 / 20)
    assert Basis(n_rbf=5, poly_order=-1)(z).shape == (11, 5)
    assert Basis.from_dict(b.to_dict()) == b


@pytest.mark.parametrize('kwargs', [dict(poly_order=4), dict(poly_order=-2), dict(width=0.0), dict(n_rbf=0, poly_order=-1)])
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
        np.testing.assert_allclose(cov[t], phi @ pm.cov @ phi.T + np.diag(pm.noise_var), atol=1e-12)
    _, blocks = pm.marginal(z, block=2)
    assert blocks.shape == (4, 2, 2, 2)
    np.testing.assert_allclose(blocks[:, 1], cov[:, 2:, 2:], atol=1e-14)


def test_log_likelihood_matches_dense_gaussian():
    rng = np.random.default_rng(1)
    pm = random_promp(rng, M=2)
    trajs = []
    for T in (7, 9, 12):
        z = np.sort(np.concatenate([[0, 1], rng.uniform(0, 1, T - 2)]))
        trajs.append((z, rng.standard_normal((T, 2))))
    ll = pm.log_likelihood(trajs)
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
    np.testing.assert_allclose(got.mean, pm.mean + gain @ (values[observed] - H @ pm.mean), atol=1e-10)
    np.testing.assert_allclose(got.cov, pm.cov - gain @ H @ pm.cov, atol=1e-10)
    assert np.array_equal(got.cov, got.cov.T)
    assert got is not pm and not np.array_equal(got.mean, pm.mean)


def test_conditioning_that_is_not_positive_definite_raises():
    rng = np.random.default_rng(3)
    pm = random_promp(rng, M=1, basis=Basis(n_rbf=2, poly_order=-1))
    with pytest.raises(CovarianceError, match='singular'):
        pm.condition([0.5], [[0.0]], -100.0 * np.ones((1, 1, 1)))


def sample_trajectories(pm, rng, n, lengths=(40, 80)):
    trajs = []
    for _ in range(n):
        z = np.linspace(0, 1, rng.integers(*lengths))
        trajs.append((z, pm.sample(z, 1, rng)[0]))
    return trajs


def test_em_objective_never_decreases():
    for seed in range(4):
        rng = np.random.default_rng(seed)
        pm = random_promp(rng, M=3, basis=Basis(n_rbf=8, poly_order=3))
        fit = ProMP.fit(sample_trajectories(pm, rng, 6), pm.basis, max_iter=40, tol=0.0)
        steps = np.diff(fit.summary['objective'])
        assert len(steps) == 39
        assert steps.min() >= -1e-9 * abs(fit.summary['objective'][-1])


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
    assert (np.abs(m_fit - m_true) / sd_true).max() < 4 / np.sqrt(n)        # within 4 standard errors
    assert 0.8 < (sd_fit / sd_true).min() and (sd_fit / sd_true).max() < 1.2
    np.testing.assert_allclose(np.sqrt(fit.noise_var), np.sqrt(true.noise_var), rtol=0.05)
    assert fit.summary['converged']


def test_sampling_matches_the_marginal():
    rng = np.random.default_rng(6)
    pm = random_promp(rng, M=2)
    z = np.array([0.1, 0.6])
    y = pm.sample(z, 20000, rng)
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
