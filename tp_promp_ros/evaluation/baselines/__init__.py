"""Baselines of the TP-ProMP paper's evaluation, behind TP-ProMP's fit / predict interface.

:class:`ConditionedGlobalProMP` (a world-frame ProMP conditioned on start and
end points), :class:`TPGMM` (time-based TP-GMM with GMR) and :class:`SceneDMP`
(a DMP of the mean demo).  Each model has
``predict(frame_poses, phases) -> (mean (T, D), cov (T, D, D) or None)``.
Units: metres, seconds, quaternions (x, y, z, w), phases in [0, 1].
"""

from tp_promp_ros.core.demos import states_at
from .common import Endpoints, mean_trajectory
from .dmp import DMP, SceneDMP
from .global_promp import ConditionedGlobalProMP
from .tpgmm import TPGMM

__all__ = ['DMP', 'ConditionedGlobalProMP', 'Endpoints', 'SceneDMP', 'TPGMM', 'mean_trajectory', 'states_at']
