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
Baselines of the TP-ProMP paper's evaluation, behind TP-ProMP's fit / predict interface.

:class:`ConditionedGlobalProMP` (a world-frame ProMP conditioned on start and
end points), :class:`TPGMM` (time-based TP-GMM with GMR) and :class:`SceneDMP`
(a DMP of the mean demo).  Each model has
``predict(frame_poses, phases) -> (mean (T, D), cov (T, D, D) or None)``.
Units: metres, seconds, quaternions (x, y, z, w), phases in [0, 1].
"""

from tp_promp_ros.core.demos import states_at

from .common import Endpoints
from .common import mean_trajectory
from .dmp import DMP
from .dmp import SceneDMP
from .global_promp import ConditionedGlobalProMP
from .tpgmm import TPGMM

__all__ = [
    'DMP', 'ConditionedGlobalProMP', 'Endpoints', 'SceneDMP', 'TPGMM', 'mean_trajectory',
    'states_at'
]
