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
ROS arguments that rcl refuses (``rclpy.init``, ``remove_ros_args``): one line and status 2.

Light on purpose: bag_replay imports it, and its start-up must stay short.
"""

import sys

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

#: What rclpy raises for ROS arguments rcl cannot parse: a --params-file missing or malformed,
#: a -p rule without a value.
RosArgumentsError = _rclpy.RCLError


def refused(exc: Exception) -> int:
    """Print rcl's reason for refusing the ROS arguments on one line (no source lines); 2."""
    reason = ' '.join(str(exc).split(', at /')[0].replace('. Error: error not set', '').split())
    print(f'error: bad ROS arguments: {reason}', file=sys.stderr, flush=True)
    return 2
