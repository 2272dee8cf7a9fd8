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
Time-based task-parameterized GMM with Gaussian mixture regression.

After Calinon, Intell. Serv. Robot. 2016.

Learning: each demo sample is the phase t in [0, 1] and the state in every
task frame r, x_r = M_r^T (x - c_r) (positions: M_r = A_r, c_r = b_r; 7-D
states add the quaternion map of :meth:`RigidTransform.state_map`).  One
Gaussian mixture with K components is fit by EM (scikit-learn's
``GaussianMixture``, full covariances) over the stacked samples
[t, x_1, ..., x_R], initialised by splitting the phase into K equal intervals
(the tutorial's time-based initialisation).  Its marginal over [t, x_r] is
frame r's GMM: the components and their priors pi_k are shared by all frames,
as in TP-GMM; unlike the tutorial's EM, the responsibilities use the joint
density of the stacked sample, cross-frame correlations included.

Regression (tutorial eq. 13-17), per frame r and phase t: responsibilities
h_k(t) proportional to pi_k N(t | mu_k^t, Sigma_k^tt); per component
mu_k(t) = mu_k^x + Sigma_k^xt (Sigma_k^tt)^-1 (t - mu_k^t) and
Sigma_k^c = Sigma_k^xx - Sigma_k^xt (Sigma_k^tt)^-1 Sigma_k^tx; moment matching
gives mu_r(t) = sum_k h_k mu_k(t) and
Sigma_r(t) = sum_k h_k (Sigma_k^c + (mu_k(t) - mu_r(t)) (mu_k(t) - mu_r(t))^T).

Prediction for new frame poses: N(M_r mu_r + c_r, M_r Sigma_r M_r^T) per frame,
fused by the product of Gaussians exactly as TP-ProMP fuses its frames
(:func:`~tp_promp_ros.core.fusion.product_of_gaussians`, with TP-ProMP's
quaternion hemisphere handling for 7-D states; the local quaternions of the
demos are brought to one hemisphere per frame before EM, as TP-ProMP does).

Units: positions in metres, quaternions (x, y, z, w), phases in [0, 1].
"""

import warnings

import numpy as np
from scipy.special import logsumexp
from tp_promp_ros.core.demos import check_demos
from tp_promp_ros.core.demos import check_frame_poses
from tp_promp_ros.core.demos import check_phases
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.demos import states_at
from tp_promp_ros.core.errors import CovarianceError
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.frame_sets import frame_trajectories
from tp_promp_ros.core.fusion import fuse_frames

#: Candidate numbers of components, chosen on the validation demo (the TP-ProMP paper: 2-10).
COMPONENT_CANDIDATES = tuple(range(2, 11))
#: Added to the diagonal of every component covariance (phase^2 and m^2): keeps EM well posed.
REG_COVAR = 1e-6
#: Phases the validation error is measured at.
N_VALIDATION_PHASES = 101


class TPGMM:
    """
    A time-based TP-GMM: priors (K,), means (K, 1 + R D), covariances (K, 1 + R D, 1 + R D).

    Coordinate 0 is the phase, then frame r's local state occupies columns
    1 + r D .. 1 + (r + 1) D.  Use :meth:`fit` or :meth:`fit_selected`, then
    :meth:`predict`.
    """

    def __init__(self, priors, means, covs, frame_names, dim, summary=None):
        priors, means, covs = (np.asarray(a, dtype=float) for a in (priors, means, covs))
        self.frame_names = tuple(frame_names)
        self.dim = int(dim)
        n = 1 + self.dim * len(self.frame_names)
        K = priors.shape[0]
        if priors.shape != (K,) or means.shape != (K, n) or covs.shape != (K, n, n):
            raise TPProMPError(
                f'TP-GMM: with {len(self.frame_names)} frames of dimension {self.dim} expected '
                'priors '
                f'({K},), means ({K}, {n}), covs ({K}, {n}, {n}); got {priors.shape}, '
                f'{means.shape}, '
                f'{covs.shape}')
        if not (np.all(np.isfinite(means)) and np.all(np.isfinite(covs)) and np.all(priors > 0)):
            raise CovarianceError('TP-GMM: parameters must be finite with positive priors')
        self.priors, self.means, self.covs = priors / priors.sum(), means, covs
        self.summary = dict(summary or {})

    @property
    def n_components(self):
        return self.priors.shape[0]

    @property
    def n_frames(self):
        return len(self.frame_names)

    # -- learning -------------------------------------------------------------------
    @classmethod
    def fit(cls, demos, n_components, reg_covar=REG_COVAR, max_iter=200, tol=1e-3, random_state=0):
        """
        EM over the stacked [phase, local states] of all demos; see the module docstring.

        tol: stop when the EM lower bound per sample gains less (scikit-learn's default).
        """
        from sklearn.exceptions import ConvergenceWarning  # imported here: it takes half a second
        from sklearn.mixture import GaussianMixture

        demos, names = check_demos(demos)
        K = int(n_components)
        if K < 1:
            raise TPProMPError(f'TP-GMM: need at least 1 component, got {n_components}')
        D = demos[0].dim
        data = np.concatenate(
            [np.column_stack([z, s]) for z, s in frame_trajectories(demos, names)])
        bins = np.minimum((data[:, 0] * K).astype(int), K - 1)
        counts = np.bincount(bins, minlength=K)
        if counts.min() < data.shape[1] + 1:
            raise TPProMPError(
                f'TP-GMM: {K} components need at least {data.shape[1] + 1} samples in each of '
                f'{K} equal phase intervals, got {counts.tolist()}')
        means0 = np.stack([data[bins == k].mean(axis=0) for k in range(K)])
        covs0 = np.stack([
            np.cov(data[bins == k], rowvar=False) + reg_covar * np.eye(data.shape[1])
            for k in range(K)
        ])
        precisions0 = np.linalg.inv(covs0)
        gmm = GaussianMixture(K, covariance_type='full', reg_covar=reg_covar, max_iter=max_iter,
                              tol=tol, weights_init=counts / counts.sum(), means_init=means0,
                              precisions_init=0.5 * (precisions0 + np.swapaxes(precisions0, 1, 2)),
                              random_state=random_state)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', ConvergenceWarning)
            try:
                gmm.fit(data)
            except ValueError as e:
                raise CovarianceError(f'TP-GMM with {K} components: EM failed ({e})') from None
        summary = {'n_components': K, 'n_demos': len(demos), 'converged': bool(gmm.converged_),
                   'n_iter': int(gmm.n_iter_), 'lower_bound': float(gmm.lower_bound_)}
        return cls(gmm.weights_, gmm.means_, gmm.covariances_, names, D, summary)

    @classmethod
    def fit_selected(cls, demos, validation, candidates=COMPONENT_CANDIDATES, **options):
        """
        Fit every candidate number of components.

        Keep the one whose mean is closest to ``validation``.

        Closeness: the position distance (m) between the predicted mean for the
        validation demo's scene and the validation demo, averaged over
        ``N_VALIDATION_PHASES`` phases.  A candidate that cannot be fit (too few
        samples per phase interval, or EM collapsing a component) is skipped.  The model's
        summary records
        every candidate's validation error and every skipped candidate's reason.
        """
        if not isinstance(validation, Demo):
            raise TPProMPError(
                f'TP-GMM: the validation demo must be a Demo, got {type(validation).__name__}')
        candidates = [int(k) for k in candidates]
        if not candidates:
            raise TPProMPError('TP-GMM: no candidate numbers of components')
        phases = np.linspace(0.0, 1.0, N_VALIDATION_PHASES)
        target = states_at(validation, phases)[:, :3]
        best, scores, failed = None, {}, {}
        for k in candidates:
            try:
                model = cls.fit(demos, k, **options)
            except TPProMPError as e:
                failed[k] = str(e)
                continue
            scores[k] = float(
                np.linalg.norm(
                    model.predict(validation.frames, phases)[0][:, :3] - target, axis=1).mean())
            if best is None or scores[k] < scores[best.n_components]:
                best = model
        if best is None:
            raise TPProMPError('TP-GMM: no candidate number of components could be fit: ' +
                               '; '.join(failed.values()))
        best.summary.update(validation_error_m=scores, failed_candidates=failed)
        return best

    # -- regression and prediction ------------------------------------------------------
    def regress(self, phases):
        """
        GMR of every frame's local state on the phase.

        Means (T, R, D), covariances (T, R, D, D).
        """
        t = check_phases(phases)
        R, D = self.n_frames, self.dim
        mu_t, var_t = self.means[:, 0], self.covs[:, 0, 0]  # (K,), (K,)
        log_h = np.log(self.priors) - 0.5 * (
            (t[:, None] - mu_t)**2 / var_t + np.log(2 * np.pi * var_t))
        h = np.exp(log_h - logsumexp(log_h, axis=1, keepdims=True))                      # (T, K)
        gain = self.covs[:, 1:, 0] / var_t[:, None]  # (K, R D)
        mu_k = self.means[None, :, 1:] + gain[None] * (t[:, None, None] - mu_t[None, :, None]
                                                       )  # (T, K, R D)
        mu_k = mu_k.reshape(len(t), -1, R, D)
        r = np.arange(R)
        blocks = self.covs[:, 1:, 1:].reshape(-1, R, D, R, D)[:, r, :, r, :]  # (R, K, D, D)
        g = gain.reshape(-1, R, D)  # (K, R, D)
        cond = blocks - np.einsum('krd,kre,k->rkde', g, g, var_t)  # (R, K, D, D)
        mean = np.einsum('tk,tkrd->trd', h, mu_k)
        dev = mu_k - mean[:, None]
        cov = np.einsum('tk,rkde->trde', h, cond) + np.einsum('tk,tkrd,tkre->trde', h, dev, dev)
        return mean, 0.5 * (cov + np.swapaxes(cov, -1, -2))

    def predict_frames(self, frame_poses, phases):
        """
        Each frame's regression mapped to the world: means (T, R, D), covariances (T, R, D, D).

        Quaternion means (7-D) are normalised.
        """
        maps = [p.state_map(self.dim) for p in check_frame_poses(frame_poses, self.frame_names)]
        M = np.stack([m for m, _ in maps])
        c = np.stack([c for _, c in maps])
        mean, cov = self.regress(phases)
        mean = np.einsum('rde,tre->trd', M, mean) + c
        if self.dim == 7:
            mean[..., 3:] /= np.linalg.norm(mean[..., 3:], axis=-1, keepdims=True)
        return mean, M @ cov @ np.swapaxes(M, -1, -2)

    def predict(self, frame_poses, phases):
        """
        World mean (T, D) and covariance (T, D, D): the frames fused by the product of Gaussians.

        The fusion is TP-ProMP's (quaternions brought to one hemisphere first, the
        fused quaternion normalised).
        """
        return fuse_frames(*self.predict_frames(frame_poses, phases), self.dim)
