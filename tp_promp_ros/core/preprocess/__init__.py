"""Preprocessing of raw demonstrations (TP-ProMP sec. II-B, II-C): ROS-free, numpy + scipy.

segmentation.py  cropping to the motion (speed threshold with hysteresis), splitting at rests, glitch repair
resample.py      resampling to a common time step: positions linear / cubic spline, quaternions slerp
dtw.py           slope-constrained DTW on gripper speed onto the median-duration demo; time normalization
outliers.py      iterative 3-sigma outlier removal on start and end points
object_pose.py   object poses from tracked parts (eq. 1) by Arun, Huang & Blostein's SVD fit
pipeline.py      RawDemo -> Pipeline.run -> training demos + Report

Units: seconds, metres, m/s, quaternions (x, y, z, w).
"""

from .dtw import Alignment, Warp, align, dtw, median_reference, time_normalization
from .object_pose import ObjectTemplate, arun_fit, choose_template, spread_off_line
from .outliers import Outlier, OutlierResult, remove_outliers
from .pipeline import DemoReport, Pipeline, PipelineResult, PreprocessError, RawDemo, Repair, Report
from .resample import PAPER_DT, interpolate_states, resample, slerp
from .segmentation import Segment, Segmentation, find_glitches, gripper_speed, repair_glitches

__all__ = ['Alignment', 'DemoReport', 'ObjectTemplate', 'Outlier', 'OutlierResult', 'PAPER_DT', 'Pipeline',
           'PipelineResult', 'PreprocessError', 'RawDemo', 'Repair', 'Report', 'Segment', 'Segmentation', 'Warp',
           'align', 'arun_fit', 'choose_template', 'dtw', 'find_glitches', 'gripper_speed', 'interpolate_states',
           'median_reference', 'remove_outliers', 'repair_glitches', 'resample', 'slerp',
           'spread_off_line', 'time_normalization']
