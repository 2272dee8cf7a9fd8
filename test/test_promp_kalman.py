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
ProMP conditioning with H cov kept per via-point phases and mask, and the basis's phase cache.

Against the dense Kalman update and the dense Gaussian evidence.
"""

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from tp_promp_ros.core.basis import Basis, CACHE_SIZE
from tp_promp_ros.core.demos import check_phases
from tp_promp_ros.core.errors import PhaseError
from tp_promp_ros.core.promp import ProMP


def random_promp(rng, M=3, basis=None):
    basis = basis or Basis(n_rbf=6, poly_order=1)
    p = M * basis.n_features
    A = rng.standard_normal((p, p)) * 0.1
    return ProMP(
        basis, rng.standard_normal(p), A @ A.T + 0.01 * np.eye(p), rng.uniform(0.01, 0.05, M)
    )


def dense_update(pm, z, values, covs, observed):
    """Conditioned (mean, cov) and log N(values; H mean, H cov H^T + C), all dense."""
    H = np.concatenate([np.kron(np.eye(pm.n_dims), pm.basis._evaluate(np.array([zv])))[o]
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


def test_kept_observation_rows_follow_phases_masks_and_values():
    rng = np.random.default_rng(4)
    pm = random_promp(rng)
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
        got, evidence = pm.condition(z, values, covs, observed, return_log_evidence=True)
        mean, cov, want = dense_update(pm, z, values, covs, observed)
        np.testing.assert_allclose(got.mean, mean, atol=1e-10)
        np.testing.assert_allclose(got.cov, cov, atol=1e-10)
        assert evidence == pytest.approx(want, rel=1e-10)
    assert len(pm._observations) <= CACHE_SIZE


def test_conditioning_a_conditioned_promp_uses_its_own_covariance():
    rng = np.random.default_rng(5)
    pm = random_promp(rng)
    once = pm.condition([0.4], rng.standard_normal((1, 3)), 0.01 * np.eye(3)[None])
    dense_once = ProMP(pm.basis, once.mean, once.cov, once.noise_var)
    for zv in (0.4, 0.7, 0.4):  # at the first via-point's phase, another, and again
        values = rng.standard_normal((1, 3))
        covs = np.diag([0.02, 0.01, 0.03])[None]
        got, evidence = once.condition([zv], values, covs, return_log_evidence=True)
        mean, cov, want = dense_update(dense_once, [zv], values, covs, np.ones((1, 3), bool))
        np.testing.assert_allclose(got.mean, mean, atol=1e-10)
        np.testing.assert_allclose(got.cov, cov, atol=1e-10)
        np.testing.assert_allclose(got.marginal([0.1, 0.4, 0.7])[1],
                                   ProMP(pm.basis, mean, cov, pm.noise_var).marginal(
                                       [0.1, 0.4, 0.7])[1], atol=1e-10)
        assert evidence == pytest.approx(want, rel=1e-10)


def test_basis_values_follow_the_phase_values_not_the_array():
    basis = Basis(n_rbf=5, poly_order=2)
    z = np.linspace(0, 1, 7)
    first = basis(z).copy()
    np.testing.assert_array_equal(first, basis._evaluate(z))
    z[3] = 0.9
    np.testing.assert_array_equal(basis(z), basis._evaluate(z))
    assert not np.array_equal(basis(z), first)
    np.testing.assert_array_equal(basis(z.tolist()), basis._evaluate(z))
    np.testing.assert_array_equal(basis(z.astype('>f8')), basis._evaluate(z))
    assert basis.checked_phases(z) is z
    for bad, match in ((np.nan, 'not finite'), (1.01, r'\[0, 1\]')):
        z[3] = bad
        for call in (basis, basis.checked_phases, check_phases):
            with pytest.raises(PhaseError, match=match):
                call(z)
    with pytest.raises(PhaseError, match='1-D'):
        basis.checked_phases(np.linspace(0, 1, 7)[:, None])
    for n in range(CACHE_SIZE + 4):
        basis(np.linspace(0, 1, 2 + n))
    assert len(basis._cache) == CACHE_SIZE
    z = np.linspace(0, 1, 2)
    np.testing.assert_array_equal(basis(z), basis._evaluate(z))
