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
Preprocessing of raw demonstrations (TP-ProMP sec. II-B, II-C): ROS-free, numpy + scipy.

segmentation.py  cropping to the motion (speed threshold with hysteresis), splitting at rests,
glitch repair
resample.py      resampling to a common time step: positions linear / cubic spline, quaternions
slerp
dtw.py           slope-constrained DTW on gripper speed onto the median-duration demo; time
normalization
outliers.py      iterative 3-sigma outlier removal on start and end points
object_pose.py   object poses from tracked parts (eq. 1) by Arun, Huang & Blostein's SVD fit
pipeline.py      RawDemo -> Pipeline.run -> training demos + Report

Units: seconds, metres, m/s, quaternions (x, y, z, w).
"""

from .dtw import align, Alignment, dtw, median_reference, time_normalization, Warp
from .object_pose import (
    arun_fit,
    choose_template,
    layout_distance,
    ObjectTemplate,
    spread_off_line,
)
from .outliers import Outlier, OutlierResult, remove_outliers
from .pipeline import (
    DemoReport,
    Pipeline,
    PipelineResult,
    PreprocessError,
    RawDemo,
    Repair,
    Report,
)
from .resample import interpolate_states, PAPER_DT, resample, slerp
from .segmentation import find_glitches, gripper_speed, repair_glitches, Segment, Segmentation

__all__ = [
    'Alignment',
    'DemoReport',
    'ObjectTemplate',
    'Outlier',
    'OutlierResult',
    'PAPER_DT',
    'Pipeline',
    'PipelineResult',
    'PreprocessError',
    'RawDemo',
    'Repair',
    'Report',
    'Segment',
    'Segmentation',
    'Warp',
    'align',
    'arun_fit',
    'choose_template',
    'dtw',
    'find_glitches',
    'gripper_speed',
    'interpolate_states',
    'layout_distance',
    'median_reference',
    'remove_outliers',
    'repair_glitches',
    'resample',
    'slerp',
    'spread_off_line',
    'time_normalization',
]
