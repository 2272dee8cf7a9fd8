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
Global ProMP baseline.

One ProMP in world coordinates, conditioned on start and end points for each scene.

The ProMP is :meth:`TPProMP.fit_global` (a single identity frame 'world', the
object poses ignored in learning).  For a new scene it is conditioned on a
via-point at phase 0 at the start and one at phase 1 at the end placed by
:class:`~.common.Endpoints` (the TP-ProMP paper's heuristic), each
with an isotropic ``via_std`` (metres).  Only positions are constrained: for
7-D states the orientation keeps the ProMP's world-frame distribution.
"""

from tp_promp_ros.core.demos import ViaPoint
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.tppromp import TPProMP

from .common import Endpoints

WORLD = {'world': RigidTransform()}
#: Std (m) of the start and end via-points.
VIA_STD = 0.01


class ConditionedGlobalProMP:
    """A world-frame ProMP and the offsets that place its start and end in a scene."""

    def __init__(self, model, endpoints, via_std=VIA_STD):
        if model.frame_names != ('world',):
            raise TPProMPError(
                'global ProMP: expected a model with the single frame "world", got '
                f'{model.frame_names}'
            )
        if not via_std > 0:
            raise TPProMPError(
                f'global ProMP: via_std must be a positive distance in metres, got {via_std}')
        self.model = model
        if not endpoints.is_fitted:
            raise TPProMPError(
                f'global ProMP: endpoints {endpoints} are not fitted to training demos')
        self.endpoints = endpoints
        self.via_std = float(via_std)

    @property
    def dim(self):
        return self.model.dim

    @classmethod
    def fit(cls, demos, endpoints=Endpoints(), via_std=VIA_STD, basis=None, learner='em'):
        """Learn the world ProMP; ``endpoints``' unset fields come from the training demos."""
        demos = list(demos)
        return cls(TPProMP.fit_global(demos, basis, learner), endpoints.fitted(demos), via_std)

    def via_points(self, frame_poses):
        """Return the start (phase 0) and end (phase 1) via-points for scene ``frame_poses``."""
        start, end = self.endpoints.positions(frame_poses)
        return [ViaPoint(0.0, start, std=self.via_std), ViaPoint(1.0, end, std=self.via_std)]

    def predict(self, frame_poses, phases):
        """World mean (T, D) and covariance (T, D, D) conditioned on this scene's start and end."""
        return self.model.condition(WORLD, self.via_points(frame_poses)).predict(WORLD, phases)
