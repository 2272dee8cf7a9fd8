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
to it (test/test_promp.py).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotri

from .errors import CovarianceError

#: SPD matrices of 2 x this many rows or more are inverted by halves
#: (:func:`spd_inverse_by_halves`; 300 weights: halves of 150, then 75), smaller ones by potrf +
#: potri.
HALVES_MIN = 64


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
