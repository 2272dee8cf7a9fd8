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
Basis functions psi(z) of a ProMP over the phase z in [0, 1].

K = n_rbf Gaussian radial basis functions with centres evenly spaced on
[0, 1], plus polynomial terms 1, z, ..., z^poly_order (TP-ProMP, sec. II-D).
The RBFs are not normalised: with a constant polynomial term a normalised set
would be collinear with it.  For a D-dimensional trajectory the observation
matrix is block diagonal, Phi_t = I_D kron psi(z_t)^T, so weights are laid out
dimension-major: w = (w_1[0..K), w_2[0..K), ...).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .demos import check_phases
from .errors import TPProMPError

MAX_POLY_ORDER = 3


class Basis:
    """
    Gaussian RBF + polynomial basis.

    n_rbf:      number of Gaussian bumps (default 21).
    width:      standard deviation of each bump in phase units; default the
                spacing between centres, 1 / (n_rbf - 1).
    poly_order: highest polynomial power (0..3), or -1 for none.
    """

    def __init__(self, n_rbf: int = 21, width: float | None = None, poly_order: int = 3) -> None:
        n_rbf = int(n_rbf)
        poly_order = int(poly_order)
        if n_rbf < 0 or (n_rbf == 0 and poly_order < 0):
            raise TPProMPError(
                f'basis: need at least one basis function (n_rbf={n_rbf}, poly_order={poly_order})'
            )
        if not -1 <= poly_order <= MAX_POLY_ORDER:
            raise TPProMPError(
                f'basis: poly_order must be -1 (none) .. {MAX_POLY_ORDER}, got {poly_order}'
            )
        if width is None:
            width = 1.0 / max(n_rbf - 1, 1)
        width = float(width)
        if not (np.isfinite(width) and width > 0):
            raise TPProMPError(f'basis: width must be a positive phase span, got {width}')
        self.n_rbf = n_rbf
        self.width = width
        self.poly_order = poly_order
        self.centres = np.linspace(0.0, 1.0, n_rbf) if n_rbf > 1 else np.full(n_rbf, 0.5)

    @property
    def n_features(self) -> int:
        """K, the number of weights per trajectory dimension."""
        return self.n_rbf + self.poly_order + 1

    def __call__(self, phases: ArrayLike, what: str = 'phases') -> np.ndarray:
        """
        Return psi(z) at each phase.

        Parameters
        ----------
        phases : array_like, shape (T,)
            Phases z in [0, 1].
        what : str
            What the phases are, for the error if they are not phases.

        Returns
        -------
        array, shape (T, K)
            The RBFs exp(-(z - c_k)^2 / (2 width^2)), then 1, z, ..., z^poly_order.

        """
        z = check_phases(phases, what)
        rbf = np.exp(-0.5 * ((z[:, None] - self.centres[None, :]) / self.width) ** 2)
        poly = z[:, None] ** np.arange(self.poly_order + 1)[None, :]
        return np.concatenate([rbf, poly], axis=1)

    def to_dict(self) -> dict[str, Any]:
        return {
            'type': 'rbf+poly',
            'n_rbf': self.n_rbf,
            'width': self.width,
            'poly_order': self.poly_order,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Basis:
        if d.get('type') != 'rbf+poly':
            raise TPProMPError(f'basis: unknown type {d.get("type")!r}')
        return cls(n_rbf=d['n_rbf'], width=d['width'], poly_order=d['poly_order'])

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Basis) and self.to_dict() == other.to_dict()

    def __repr__(self) -> str:
        return f'Basis(n_rbf={self.n_rbf}, width={self.width:.4g}, poly_order={self.poly_order})'
