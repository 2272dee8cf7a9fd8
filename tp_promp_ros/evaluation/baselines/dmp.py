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
Dynamic Movement Primitive baseline.

After Ijspeert et al., Neural Computation 2013; as used by Stulp et al.

One discrete DMP per state dimension, all sharing the canonical system:

    tau z' = alpha_z (beta_z (g - y) - z) + f(x),   tau y' = z,   tau x' = -alpha_x x,
    f(x) = sum_i psi_i(x) w_i / sum_i psi_i(x) * x * (g - y0),   psi_i(x) = exp(-h_i (x - c_i)^2).

Time is normalised by the movement duration tau (s), s = t / tau = the phase,
so tau cancels and the DMP is learned and integrated in phase; predictions
are therefore given at phases in [0, 1] like every other method.

Learning (locally weighted regression, Ijspeert 2013 eq. 2.14): from one
demonstrated trajectory y(s) with start y0 and goal g, the target forcing
term is f_target = y'' - alpha_z (beta_z (g - y) - y'), and with
xi_s = x(s) (g - y0) each w_i = sum_s xi_s psi_i f_target / sum_s xi_s^2 psi_i.

Generalisation: integrating from a new start y0' to a new goal g' scales the
forcing term by (g' - y0') / (g - y0) per dimension (the Ijspeert scaling;
Stulp's dmpbbo calls it G_MINUS_Y0_SCALING).  A dimension whose demonstrated
amplitude |g - y0| is below ``MIN_AMPLITUDE`` cannot be scaled (the ratio is
undefined); its forcing term is replayed unscaled.  The scaling is the DMP's
known weak point: when the demonstrated amplitude of a dimension is small and
the new one large, or of the other sign, the learned shape is magnified or
mirrored in that dimension.

The baseline (:class:`SceneDMP`) learns one DMP from the time-normalised
mean of the training demos and takes the start and goal positions of a new
scene from its objects (:class:`~.common.Endpoints`); for 7-D states
the start and goal orientations are the mean demo's own, and the predicted
quaternions (x, y, z, w) are renormalised.
"""

import numpy as np
from tp_promp_ros.core.demos import check_demos
from tp_promp_ros.core.demos import check_phases
from tp_promp_ros.core.errors import TPProMPError

from .common import Endpoints
from .common import mean_trajectory

ALPHA_Z = 25.0
BETA_Z = ALPHA_Z / 4.0          # critically damped
#: The canonical state at the end of the movement, x(1) = exp(-alpha_x).
X_END = 0.01
ALPHA_X = -np.log(X_END)
#: Demonstrated |g - y0| (state units: m, or quaternion components) below which a dimension is not
#: scaled.
MIN_AMPLITUDE = 1e-6
#: Samples of the mean demo the DMP is learned from, and Euler steps of one rollout over s in [0,
#: 1].
N_LEARN = 200
N_STEPS = 2000


class DMP:
    """
    Discrete DMPs for D dimensions with a shared canonical system and K basis functions.

    weights (D, K); y0, goal (D,): the demonstrated start and goal.
    """

    def __init__(self, weights, y0, goal, n_basis):
        self.n_basis = int(n_basis)
        self.weights = np.asarray(weights, dtype=float)
        self.y0 = np.asarray(y0, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        D = self.y0.shape[0]
        if self.weights.shape != (D, self.n_basis) or self.goal.shape != (D,):
            raise TPProMPError(f'DMP: expected weights ({D}, {self.n_basis}) and goal ({D},), got '
                               f'{self.weights.shape} and {self.goal.shape}')
        # Centres evenly spaced in phase; neighbouring basis functions cross at half height.
        self.centres = np.exp(-ALPHA_X * np.linspace(0.0, 1.0, self.n_basis))
        gaps = np.abs(np.diff(self.centres))
        gaps = np.append(gaps, gaps[-1]) if self.n_basis > 1 else np.ones(1)
        self.widths = 4.0 * np.log(2.0) / gaps ** 2

    @property
    def dim(self):
        return self.y0.shape[0]

    def _psi(self, x):
        """Basis activations psi_i(x) (N, K) at canonical states x (N,)."""
        return np.exp(-self.widths * (x[:, None] - self.centres) ** 2)

    @classmethod
    def learn(cls, phases, y, n_basis=25):
        """
        Learn DMPs reproducing the trajectory y (T, D).

        y is sampled at increasing phases (T,) from 0 to 1.
        """
        s = check_phases(phases, 'DMP phases')
        y = np.asarray(y, dtype=float)
        if y.ndim != 2 or y.shape[0] != s.shape[0] or s.shape[0] < 3:
            raise TPProMPError(
                f'DMP: need a trajectory (T >= 3, D) at T phases, got {y.shape} at {s.shape[0]}')
        if s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
            raise TPProMPError('DMP: phases must increase strictly from 0 to 1')
        if int(n_basis) < 1:
            raise TPProMPError(f'DMP: need at least 1 basis function, got {n_basis}')
        dmp = cls(np.zeros((y.shape[1], int(n_basis))), y[0], y[-1], n_basis)
        yd = np.gradient(y, s, axis=0, edge_order=2)
        ydd = np.gradient(yd, s, axis=0, edge_order=2)
        f_target = ydd - ALPHA_Z * (BETA_Z * (dmp.goal - y) - yd)                  # (T, D)
        x = np.exp(-ALPHA_X * s)
        psi = dmp._psi(x)                                                           # (T, K)
        xs = x[:, None] * dmp._amplitude(dmp.y0, dmp.goal)  # (T, D): s_t = x (g - y0)
        dmp.weights = (np.einsum('td,tk,td->dk', xs, psi, f_target)
                       / np.einsum('td,tk->dk', xs ** 2, psi))
        return dmp

    def _amplitude(self, y0, goal):
        """
        Per dimension g - y0 of a movement.

        1 where the demonstrated amplitude is too small to scale.
        """
        return np.where(np.abs(self.goal - self.y0) < MIN_AMPLITUDE, 1.0, goal - y0)

    def rollout(self, phases, y0=None, goal=None):
        """
        Return states (T, D) at ``phases`` of the movement from y0 to goal.

        y0 and goal default to the demonstrated ones.
        """
        z = check_phases(phases)
        y0 = self.y0 if y0 is None else np.asarray(y0, dtype=float)
        goal = self.goal if goal is None else np.asarray(goal, dtype=float)
        amplitude = self._amplitude(y0, goal)
        ds = 1.0 / N_STEPS
        grid = np.linspace(0.0, 1.0, N_STEPS + 1)
        x = np.exp(-ALPHA_X * grid)
        psi = self._psi(x)
        forcing = (psi / psi.sum(
            axis=1, keepdims=True)) @ self.weights.T * x[:, None] * amplitude  # (N + 1, D)
        y, v = y0.copy(), np.zeros_like(y0)
        out = np.empty((N_STEPS + 1, self.dim))
        out[0] = y
        for k in range(N_STEPS):  # semi-implicit Euler
            v = v + ds * (ALPHA_Z * (BETA_Z * (goal - y) - v) + forcing[k])
            y = y + ds * v
            out[k + 1] = y
        return np.column_stack([np.interp(z, grid, out[:, d]) for d in range(self.dim)])


class SceneDMP:
    """
    The DMP baseline.

    A DMP of the mean training demo, started and ended at a new scene's objects.
    """

    def __init__(self, dmp, endpoints):
        if not endpoints.is_fitted:
            raise TPProMPError(f'DMP: endpoints {endpoints} are not fitted to training demos')
        self.dmp = dmp
        self.endpoints = endpoints

    @property
    def dim(self):
        return self.dmp.dim

    @classmethod
    def fit(cls, demos, endpoints=Endpoints(), n_basis=25):
        """
        Learn from the time-normalised mean demo.

        ``endpoints``' unset fields come from the training demos.
        """
        demos, _ = check_demos(demos)
        phases = np.linspace(0.0, 1.0, N_LEARN)
        return cls(DMP.learn(phases, mean_trajectory(demos, phases), n_basis),
                   endpoints.fitted(demos))

    def predict(self, frame_poses, phases):
        """
        World states (T, D) from this scene's start to its goal, and None.

        A DMP has no covariance.
        """
        start, end = self.endpoints.positions(frame_poses)
        y0, goal = self.dmp.y0.copy(), self.dmp.goal.copy()
        y0[:3], goal[:3] = start, end
        states = self.dmp.rollout(phases, y0, goal)
        if self.dim == 7:
            states[:, 3:] /= np.linalg.norm(states[:, 3:], axis=1, keepdims=True)
        return states, None
