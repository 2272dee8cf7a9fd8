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
Inverses of symmetric positive definite matrices, as EM needs them (:mod:`.promp`).

:func:`spd_inverse` is the reference: one Cholesky factor (LAPACK potrf, then potri).
:func:`spd_inverse_by_halves` is the fast path EM uses on a few hundred weights, tested equal
to it (test/test_promp.py).  :func:`low_rank_posteriors`: EM's E-step when the weight
covariance is block diagonal plus low rank (after block-diagonal posteriors), by Woodbury.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotri

from .errors import CovarianceError

#: SPD matrices of 2 x this many rows or more are inverted by halves
#: (:func:`spd_inverse_by_halves`; 300 weights: halves of 150, then 75), smaller ones by potrf +
#: potri.
HALVES_MIN = 64
#: :func:`low_rank_posteriors` on at least this many weights, and a rank of at most this
#: fraction of them (below, the (p, p) inverses cost less: bench numbers in :func:`low_rank_pays`).
LOW_RANK_MIN_WEIGHTS, LOW_RANK_MAX_FRACTION = 80, 0.2


def cholesky(S: np.ndarray, what: str) -> np.ndarray:
    """Return the lower Cholesky factor of ``S``; CovarianceError naming ``what`` if not SPD."""
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise CovarianceError(f'{what}: not positive definite') from None


def spd_inverse(A: np.ndarray, what: str) -> tuple[np.ndarray, float]:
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


def spd_inverse_by_halves(A: np.ndarray, what: str) -> tuple[np.ndarray, float]:
    """
    :func:`spd_inverse` by the 2 x 2 block inverse; the halves are inverted the same way.

    A = [[A11, A12], [A12^T, A22]] with Schur complement Sc = A22 - A12^T W, W = A11^-1 A12
    (SPD when A is): A^-1 = [[A11^-1 + X W^T, -X], [-X^T, Sc^-1]] with X = W Sc^-1, and
    log det A = log det A11 + log det Sc.  A quarter more arithmetic than potrf + potri, most
    of it in matrix products, which run at about three times the rate of potri's triangular
    inverse on a few hundred weights: 0.8x the time at p = 300.  A is not overwritten.
    """
    n = len(A)
    if n < 2 * HALVES_MIN:
        return spd_inverse(np.array(A), what)
    h = n // 2
    A11_inv, logdet_11 = spd_inverse_by_halves(A[:h, :h], what)
    W = A11_inv @ A[:h, h:]
    Sc_inv, logdet_sc = spd_inverse_by_halves(A[h:, h:] - A[h:, :h] @ W, what)
    X = W @ Sc_inv
    XW = X @ W.T  # W Sc^-1 W^T, symmetric up to rounding: made exactly so
    inv = np.empty_like(A)
    inv[:h, :h] = A11_inv + 0.5 * (XW + XW.T)
    inv[:h, h:] = -X
    inv[h:, :h] = -X.T
    inv[h:, h:] = Sc_inv
    return inv, logdet_11 + logdet_sc


def block_inverse(blocks: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """
    Inverses and log determinants of a stack of SPD blocks, from their Cholesky factors.

    Parameters
    ----------
    blocks : array, shape (..., K, K)
        SPD matrices.
    what : str
        Named in the CovarianceError when one is not positive definite.

    Returns
    -------
    inverse : array, shape (..., K, K)
        Exactly symmetric.
    logdet : array, shape (...)

    """
    L = cholesky(blocks, what)
    L_inv = np.linalg.inv(L)  # triangular: A^-1 = L^-T L^-1
    return np.swapaxes(L_inv, -1, -2) @ L_inv, 2.0 * np.log(
        np.diagonal(L, axis1=-2, axis2=-1)).sum(axis=-1)


def low_rank_pays(p: int, r: int) -> bool:
    """
    Whether :func:`low_rank_posteriors` takes less time than inverting each (p, p) matrix.

    Measured on 1 and 5 precisions, one BLAS thread: 0.15 - 0.3x the time at p = 300, r = 5 -
    20, 0.5 - 0.7x at r = 45; 0.4 - 0.8x at p = 108 - 168, r <= p / 5; 0.8 - 0.95x at p = 84,
    r = 5; 1.4x at p = 54 - 66 with one precision.
    """
    return p >= LOW_RANK_MIN_WEIGHTS and r <= LOW_RANK_MAX_FRACTION * p


def low_rank_posteriors(
    blocks: np.ndarray, D: np.ndarray, H: np.ndarray
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """
    Return the E-step's inverses for a weight covariance block diagonal plus low rank (Woodbury).

    The covariance C = B + D D^T (B = blockdiag(blocks)) after an M-step on block-diagonal
    posteriors: C^-1 = B^-1 - U U^T with U = B^-1 D L_c^-T, L_c L_c^T = I + D^T B^-1 D; each
    precision P_g = C^-1 + blockdiag(H_g) = A_g - U U^T (A_g = B^-1 + blockdiag(H_g), block
    diagonal) has P_g^-1 = A_g^-1 + V_g V_g^T with V_g = A_g^-1 U L_g^-T, L_g L_g^T =
    I - U^T A_g^-1 U, and log det P_g = log det A_g + log det (L_g L_g^T).  Block (K x K)
    factorisations and products with the r columns of D only: p^2 r work where inverting each
    (p, p) matrix is p^3.

    Parameters
    ----------
    blocks : array, shape (M, K, K)
        B's diagonal blocks, SPD.
    D : array, shape (p, r)
        The low-rank part, p = M K.
    H : array, shape (G, M, K, K)
        Each precision's data term blocks (PSD).

    Returns
    -------
    C_inv : array, shape (p, p)
    logdet_C : float
    S : array, shape (G, p, p)
        P_g^-1.
    logdet_P : array, shape (G,)

    """
    M, K, _ = blocks.shape
    p, r = D.shape
    idx = np.arange(M)
    B_inv, logdet_B = block_inverse(blocks, 'weight covariance')
    F = (B_inv @ D.reshape(M, K, r)).reshape(p, r)  # B^-1 D
    Lc = cholesky(np.eye(r) + D.T @ F, 'weight covariance')
    U = np.linalg.solve(Lc, F.T).T  # B^-1 D Lc^-T
    C_inv = -U @ U.T
    C_inv.reshape(M, K, M, K)[idx, :, idx, :] += B_inv
    A_inv, logdet_A = block_inverse(B_inv[None] + H, 'posterior weight precision')
    E = (A_inv @ U.reshape(M, K, r)).reshape(len(H), p, r)  # A_g^-1 U
    Lg = cholesky(np.eye(r) - np.swapaxes(U[None], -1, -2) @ E, 'posterior weight precision')
    V = np.swapaxes(np.linalg.solve(Lg, np.swapaxes(E, -1, -2)), -1, -2)  # A_g^-1 U Lg^-T
    S = V @ np.swapaxes(V, -1, -2)
    S.reshape(len(H), M, K, M, K)[:, idx, :, idx, :] += np.swapaxes(A_inv, 0, 1)
    logdet_C = logdet_B.sum() + 2.0 * np.log(np.diagonal(Lc)).sum()
    logdet_P = logdet_A.sum(axis=-1) + 2.0 * np.log(np.diagonal(Lg, axis1=-2, axis2=-1)).sum(-1)
    return C_inv, float(logdet_C), S, logdet_P
