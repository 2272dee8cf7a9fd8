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
The frames' Gaussians in the world and their product (TP-ProMP eq. 8-9), per phase.

Each frame r predicts N(mu_r, Sigma_r) in its own coordinates; mapped to the world it is
N(M_r mu_r + c_r, M_r Sigma_r M_r^T) (:func:`to_world`), and the frames are fused by the
product of Gaussians, Sigma = (sum_r Sigma_r^-1)^-1, mu = Sigma sum_r Sigma_r^-1 mu_r
(:func:`product_of_gaussians`, or :func:`gain_product` from the covariances; :func:`fuse_frames`
with the quaternion hemispheres of 7-D states).  :func:`fuse_positions` is the same for 3-D
positions from the frames' local information form, the fast path of a prediction plan.
"""

from __future__ import annotations

import numpy as np

from .errors import CovarianceError
from .frames import continuous_quaternions
from .spd import block_inverse


def to_world(
    maps: np.ndarray, offsets: np.ndarray, means: np.ndarray, covs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """
    Map each frame's local Gaussian to the world: N(M_r mu_r + c_r, M_r Sigma_r M_r^T) (eq. 8).

    Parameters
    ----------
    maps : array, shape (R, D, D)
        M_r, each frame's state map (:meth:`.RigidTransform.state_map`): the rotation A_r
        for positions, with the quaternion product q_A * q for 7-D states.
    offsets : array, shape (R, D)
        c_r: the frame's origin b_r (then zeros for the quaternion).
    means : array, shape (T, R, D)
        mu_r, the frames' local means.
    covs : array, shape (T, R, D, D)
        Sigma_r, their local covariances.

    Returns
    -------
    means : array, shape (T, R, D)
        The frames' means in the world.
    covs : array, shape (T, R, D, D)
        Their covariances in the world.

    """
    return (
        np.einsum('rde,tre->trd', maps, means) + offsets,
        maps @ covs @ np.swapaxes(maps, -1, -2),
    )


#: Flat indices into a 3x3 matrix of the two products whose difference is each entry of its
#: adjugate, (0, 0) .. (2, 2): adj_ij = S_ab S_cd - S_ef S_gh, from the upper triangle only, so
#: that the adjugate of a symmetric matrix is exactly symmetric.
_ADJUGATE = np.array([
    [4, 8, 5, 5], [2, 5, 1, 8], [1, 5, 2, 4],
    [2, 5, 1, 8], [0, 8, 2, 2], [2, 1, 0, 5],
    [1, 5, 2, 4], [2, 1, 0, 5], [0, 4, 1, 1],
]).T


def inverse_spd(S: np.ndarray, what: str) -> np.ndarray:
    """
    Return the inverses of symmetric positive definite matrices (..., D, D), symmetric.

    3x3 ones (positions) by their adjugate over their determinant: np.linalg.inv loops over
    the matrices at about 0.5 us each, and a prediction inverts one per phase and frame.
    Others from their Cholesky factors.  Either way a matrix that is not positive definite
    is refused (CovarianceError naming ``what``), not inverted into a meaningless precision.
    """
    if S.shape[-1] != 3:
        return block_inverse(S, what)[0]
    flat = S.reshape(-1, 9)
    factors = flat[:, _ADJUGATE]  # (N, 4, 9)
    adjugate = factors[:, 0] * factors[:, 1] - factors[:, 2] * factors[:, 3]
    determinant = (flat[:, :3] * adjugate[:, :3]).sum(axis=1)
    # Sylvester's criterion: all three leading minors positive (adj_22 = S00 S11 - S01^2); the
    # determinant alone passes a matrix with two negative eigenvalues.  NaN fails; no
    # matrices (a prediction at no phases) pass
    if not ((flat[:, 0] > 0).all() and (adjugate[:, 8] > 0).all() and (determinant > 0).all()):
        raise CovarianceError(f'{what}: a covariance is singular or not positive definite')
    return (adjugate / determinant[:, None]).reshape(S.shape)


def product_of_gaussians(
    means: np.ndarray, precisions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """
    Fuse R Gaussians per point by their product (eq. 9), in information form.

    Sigma = (sum_r Sigma_r^-1)^-1 and mu = Sigma sum_r Sigma_r^-1 mu_r.

    Parameters
    ----------
    means : array, shape (..., R, D)
        The R Gaussians' means mu_r.
    precisions : array, shape (..., R, D, D)
        Their precisions Sigma_r^-1.

    Returns
    -------
    mean : array, shape (..., D)
        The product's mean mu.
    cov : array, shape (..., D, D)
        The product's covariance Sigma.

    """
    cov = inverse_spd(precisions.sum(axis=-3), 'product of Gaussians')
    information = (precisions @ means[..., None]).sum(axis=-3)  # sum_r Sigma_r^-1 mu_r
    return (cov @ information)[..., 0], cov


def gain_product(means: np.ndarray, covs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return :func:`product_of_gaussians` of R Gaussians per point from their covariances.

    The product in covariance form, the frames fused one by one: m, C of frames 1..r-1, then
    m + C S^-1 (m_r - m) and C - C S^-1 C, S = C + C_r (the Kalman update; eq. 9 again).  R - 1
    solves per point where the information form inverts R + 1 matrices (the R precisions,
    then their sum): the fusion of a 7-D plan, which has no other use for the precisions.
    Tested equal to :func:`product_of_gaussians` to rounding.

    Parameters
    ----------
    means : array, shape (..., R, D)
        The R Gaussians' means mu_r.
    covs : array, shape (..., R, D, D)
        Their covariances Sigma_r, symmetric positive definite.

    Returns
    -------
    mean : array, shape (..., D)
        The product's mean mu.
    cov : array, shape (..., D, D)
        The product's covariance Sigma, symmetric.

    """
    m, C = means[..., 0, :].copy(), covs[..., 0, :, :]  # a copy: the caller may write m
    for r in range(1, means.shape[-2]):
        try:
            m, C = gain_step(m, C, means[..., r, :], C + covs[..., r, :, :])
        except np.linalg.LinAlgError:
            raise CovarianceError('product of Gaussians: a covariance is singular') from None
    return m, 0.5 * (C + np.swapaxes(C, -1, -2))


def gain_step(
    m: np.ndarray, C: np.ndarray, m_r: np.ndarray, S: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """
    Return N(m, C) times N(m_r, C_r) in covariance form: m + C S^-1 (m_r - m), C - C S^-1 C.

    One step of :func:`gain_product` (eq. 9); m (..., D), C and S = C + C_r (..., D, D),
    symmetric.
    """
    gain = np.swapaxes(np.linalg.solve(S, C), -1, -2)  # C S^-1 = (S^-1 C)^T
    return m + (gain @ (m_r - m)[..., None])[..., 0], C - gain @ C


def fuse_frames(
    means: np.ndarray, covs: np.ndarray, dim: int, by_gain: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """
    Fuse the frames' world Gaussians at each phase (:func:`product_of_gaussians`).

    For 7-D states the frames' quaternion means are first brought to the hemisphere of the
    tightest frame at each phase, and the fused quaternion is normalised and made
    sign-continuous over phases.

    Parameters
    ----------
    means : array, shape (T, R, D)
        Each frame's mean in the world.
    covs : array, shape (T, R, D, D)
        Each frame's covariance in the world.
    dim : int
        D, 3 (position, m) or 7 (position, quaternion x, y, z, w).
    by_gain : bool
        Fuse in covariance form (:func:`gain_product`) rather than by the precisions
        (:func:`product_of_gaussians`).

    Returns
    -------
    mean : array, shape (T, D)
        The fused mean.
    cov : array, shape (T, D, D)
        The fused covariance.

    """
    if dim == 7:
        q = means[..., 3:]
        tightest = np.argmin(np.trace(covs[..., 3:, 3:], axis1=-2, axis2=-1), axis=1)
        q_ref = q[np.arange(len(q)), tightest]
        means, covs = _signed(means, covs, np.einsum('trd,td->tr', q, q_ref) < 0)
    if by_gain:
        mean, cov = gain_product(means, covs)
    else:
        mean, cov = product_of_gaussians(means, inverse_spd(covs, 'product of Gaussians'))
    if dim == 7:
        q = mean[:, 3:] / np.linalg.norm(mean[:, 3:], axis=1, keepdims=True)
        mean[:, 3:] = q
        mean, cov = _signed(mean, cov, np.einsum('td,td->t', continuous_quaternions(q), q) < 0)
    return mean, cov


def _signed(
    means: np.ndarray, covs: np.ndarray, flip: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """
    Return 7-D Gaussians with the quaternion negated where ``flip``: the same distributions.

    means (..., 7), covs (..., 7, 7), flip (...,) bool.  q and -q are one rotation, but the
    Gaussian of (p, -q) is N(S m, S C S), S = diag(1, 1, 1, -1, -1, -1, -1): the position -
    quaternion covariance changes sign with the mean (negated in the mean alone, a frame fused
    with the others pulled the position by its correlations the wrong way: 7 mm on pouring as an
    object's yaw passed 180 deg, where its quaternion, kept at w >= 0, changes sign).
    Nothing flipped (the frames and phases of most predictions): the arrays themselves.
    """
    if not flip.any():  # not the products of every mean and covariance with signs of ones
        return means, covs
    sign = np.ones(means.shape)
    sign[..., 3:] = np.where(flip, -1.0, 1.0)[..., None]
    return means * sign, covs * sign[..., :, None] * sign[..., None, :]


def fuse_positions(
    maps: np.ndarray, offsets: np.ndarray, information: np.ndarray, precisions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """
    Fuse the frames' 3-D position Gaussians in the world from their local information form.

    The fast path of :class:`.PredictionPlan` for positions, equal to :func:`to_world` then
    :func:`product_of_gaussians` (the tests hold it to them) at about a third of the cost.
    The world precision sum_r A_r Lambda_r A_r^T and information sum_r A_r Lambda_r A_r^T
    (A_r mu_r + b_r) = A_r h_r + A_r Lambda_r A_r^T b_r are linear in the frames' local
    information h_r = Lambda_r mu_r and precision Lambda_r, since vec(A Lambda A^T) =
    (A kron A) vec(Lambda): one matrix product of the 12 local numbers per frame with the
    scene's coefficients gives both at every phase.

    Parameters
    ----------
    maps : array, shape (R, 3, 3)
        A_r, the frames' rotations.
    offsets : array, shape (R, 3)
        b_r, their origins.
    information : array, shape (T, R, 3)
        h_r = Lambda_r mu_r, per phase and frame, local.
    precisions : array, shape (T, R, 3, 3)
        Lambda_r, local.

    Returns
    -------
    mean : array, shape (T, 3)
        The fused mean.
    cov : array, shape (T, 3, 3)
        The fused covariance.

    """
    T, R = information.shape[:2]
    At = np.swapaxes(maps, 1, 2)  # At[r, d, a] = A_r[a, d]
    u = (offsets[:, None, :] @ maps)[:, 0]  # A_r^T b_r
    # per frame, rows: the local h_d, then Lambda_de; columns: the world information, then
    # the world precision P_ab
    coefficients = np.zeros((R, 12, 12))
    coefficients[:, :3, :3] = At  # A_r h_r
    coefficients[:, 3:, :3] = (At[:, :, None, :] * u[:, None, :, None]).reshape(R, 9, 3)
    coefficients[:, 3:, 3:] = (At[:, :, None, :, None] * At[:, None, :, None, :]).reshape(R, 9, 9)
    local = np.concatenate([information, precisions.reshape(T, R, 9)], axis=2)
    world = local.reshape(T, R * 12) @ coefficients.reshape(R * 12, 12)  # summed over frames
    cov = inverse_spd(world[:, 3:].reshape(T, 3, 3), 'product of Gaussians')
    return (cov @ world[:, :3, None])[..., 0], cov
