"""ROS-free TP-ProMP core (numpy + scipy only).

Units everywhere: metres, seconds, quaternions (x, y, z, w), phases in [0, 1].
"""

from .basis import Basis
from .demos import Demo, ViaPoint, phase_from_times
from .errors import (CovarianceError, DemoError, FrameError, ModelFileError, PhaseError,
                     TPProMPError)
from .frames import RigidTransform
from .promp import ProMP
from .tppromp import TPProMP, fuse_frames, product_of_gaussians

__all__ = ['Basis', 'CovarianceError', 'Demo', 'DemoError', 'FrameError', 'ModelFileError',
           'PhaseError', 'ProMP', 'RigidTransform', 'TPProMP', 'TPProMPError', 'ViaPoint', 'phase_from_times',
           'fuse_frames', 'product_of_gaussians']
