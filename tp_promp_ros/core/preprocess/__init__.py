"""Preprocessing of raw demonstrations (TP-ProMP sec. II-B, II-C): ROS-free, numpy + scipy.

segmentation.py  cropping to the motion (speed threshold with hysteresis), splitting at rests, glitch repair
resample.py      resampling to a common time step: positions linear / cubic spline, quaternions slerp
dtw.py           slope-constrained DTW on gripper speed onto the median-duration demo; time normalization
outliers.py      iterative 3-sigma outlier removal on start and end points
object_pose.py   object poses from tracked parts (eq. 1) by Arun, Huang & Blostein's SVD fit
pipeline.py      RawDemo -> Pipeline.run -> training demos + Report
recordings.py    synthetic raw recordings with planted ground truth (tests, benchmarks)

Units: seconds, metres, m/s, quaternions (x, y, z, w).
"""

from .object_pose import ObjectTemplate, arun_fit, choose_template, spread_off_line
from .outliers import Outlier, OutlierResult, remove_outliers
from .resample import PAPER_DT, interpolate_states, resample, sign_continuous, slerp

__all__ = ['ObjectTemplate', 'Outlier', 'OutlierResult', 'PAPER_DT', 'arun_fit', 'choose_template',
           'interpolate_states', 'remove_outliers', 'resample', 'sign_continuous', 'slerp', 'spread_off_line']
