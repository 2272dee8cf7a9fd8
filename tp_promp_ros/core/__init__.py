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
ROS-free TP-ProMP core (numpy + scipy only).

Units everywhere: metres, seconds, quaternions (x, y, z, w), phases in [0, 1].
"""

from .basis import Basis
from .demos import Demo, phase_from_times, ViaPoint
from .errors import (
    CovarianceError,
    DemoError,
    FrameError,
    ModelFileError,
    PhaseError,
    RangeError,
    TPProMPError,
)
from .frames import RigidTransform
from .fusion import fuse_frames
from .promp import ProMP
from .tppromp import TPProMP

__all__ = [
    'Basis',
    'CovarianceError',
    'Demo',
    'DemoError',
    'FrameError',
    'ModelFileError',
    'PhaseError',
    'ProMP',
    'RangeError',
    'RigidTransform',
    'TPProMP',
    'TPProMPError',
    'ViaPoint',
    'phase_from_times',
    'fuse_frames',
]
