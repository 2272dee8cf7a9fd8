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
The predictor's latched outputs: ~/path, ~/poses, ~/uncertainty, ~/obstacle_markers, ~/progress.

Each prediction (:func:`.prediction.prediction_step`, :func:`.prediction.observed_step`) is
published by :meth:`Publishers.prediction`; ~/progress (std_msgs/Float64MultiArray, layout
:func:`msg_adapters.ros.progress_msg`) says whether the Path follows an observed motion: its
phase, duration and mode weights, or empty for the scene-only prediction.
"""

import math

from geometry_msgs.msg import PoseArray
from msg_adapters.ros import progress_msg
from nav_msgs.msg import Path
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from .common import LATCHED
from .prediction import messages


class Publishers:
    """
    The latched publishers of a predictor node, and the last obstacle choice logged.

    Logged through ``node.log`` and ``node.throttle``, in ``frame``; ~/progress exists when
    ``observed`` (the observed_topic) is not empty.
    """

    def __init__(self, node, frame: str, observed: str) -> None:
        self.log, self.throttle, self.frame = node.log, node.throttle, frame
        self.topics = [node.create_publisher(Path, '~/path', LATCHED),
                       node.create_publisher(PoseArray, '~/poses', LATCHED),
                       node.create_publisher(MarkerArray, '~/uncertainty', LATCHED),
                       node.create_publisher(MarkerArray, '~/obstacle_markers', LATCHED)]
        # ~/progress only with an observed gripper: without, the node is as it was
        self.progress_pub = observed and node.create_publisher(
            Float64MultiArray, '~/progress', LATCHED)
        self.obstacle_choice = None  # the last obstacle mode choice logged
        self.following = None  # what ~/progress says: None before the first, then True / False

    def prediction(self, step, start_ns: int, obstacles, settings, seen=None) -> None:
        """
        Publish a prediction step (outputs, ObstacleResult, infeasible) of ``start_ns``.

        ``obstacles`` are those it avoided; an infeasible one is warned of (throttled) and an
        empty Path published.  Then ~/progress of the Observation ``seen`` (:meth:`progress`).
        """
        out, avoided, infeasible = step
        if infeasible:
            self.throttle.warn('infeasible', f'publishing an empty Path: {infeasible}')
        for pub, msg in zip(self.topics, messages(out, bool(infeasible), start_ns, obstacles,
                                                  settings, self.frame)):
            if msg is not None:
                pub.publish(msg)
        # Logged when the choice changes, not its figures (at 30 Hz those change every time).
        choice = avoided and (avoided.chosen, tuple(m.feasible for m in avoided.modes))
        if avoided and choice != self.obstacle_choice:
            self.obstacle_choice = choice
            self.log.info(f'obstacles: {avoided.explanation}')
        self.progress(seen)

    def progress(self, seen=None) -> None:
        """Publish ~/progress of an Observation ``seen``, or once empty (None: the scene alone)."""
        if not self.progress_pub:
            return
        if seen is not None:
            self.progress_pub.publish(progress_msg(seen.phase, seen.duration, seen.mode_weights))
        elif self.following is not False:
            self.progress_pub.publish(progress_msg(math.nan, 0.0, []))
        self.following = seen is not None
