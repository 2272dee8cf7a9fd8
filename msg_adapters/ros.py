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
numpy <-> rclpy messages (geometry_msgs, nav_msgs, visualization_msgs).

Poses both ways; predictions as a nav_msgs/Path object (the serialized
Path and PoseArray the predictor publishes come from :mod:`msg_adapters.cdr`)
and 2-sigma ellipsoids serialized as a visualization_msgs/MarkerArray;
PoseStamped messages become via-points; obstacles come from a MarkerArray of spheres or a
PoseArray with one radius, and go out as a MarkerArray of spheres and
clearance lines.  Positions in metres, times in seconds (``*_ns``: integer
nanoseconds), quaternions (x, y, z, w).
"""

import functools
import math
from typing import Any, List, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from geometry_msgs.msg import Pose
from geometry_msgs.msg import PoseStamped
from geometry_msgs.msg import Quaternion
from nav_msgs.msg import Path
import numpy as np
from numpy.typing import ArrayLike
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray
from std_msgs.msg import Header
from std_msgs.msg import MultiArrayDimension
from std_msgs.msg import MultiArrayLayout
from tp_promp_ros.core.demos import ViaPoint
from tp_promp_ros.core.obstacles import Obstacle
from visualization_msgs.msg import Marker
from visualization_msgs.msg import MarkerArray

from .arrays import check_finite
from .arrays import check_stamps
from .arrays import ellipsoid_axes
from .arrays import MessageError
from .arrays import N_SIGMA
from .arrays import ns_to_stamp
from .arrays import point_to_array
from .arrays import rotation_quaternions
from .cdr import marker_array_cdr
from .cdr import MarkerFields
from .cdr import prediction_path_cdr

#: Colour (r, g, b) of each mode's ellipsoids, cycled; alpha is UNCERTAINTY_ALPHA.
MODE_COLOURS = ((0.12, 0.47, 0.71), (1.0, 0.50, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16),
                (0.58, 0.40, 0.74), (0.55, 0.34, 0.29))
UNCERTAINTY_ALPHA = 0.35
UNCERTAINTY_NS = 'uncertainty'
OBSTACLE_NS = 'obstacles'
#: Obstacle sphere colour (r, g, b, a); clearance lines are green when >= the margin, red when
#: short.
OBSTACLE_RGBA = (0.8, 0.1, 0.1, 0.5)
CLEAR_RGB, SHORT_RGB = (0.1, 0.7, 0.1), (0.9, 0.1, 0.1)


def time_msg(t_ns: int) -> Time:
    """Integer nanoseconds -> builtin_interfaces/Time (MessageError beyond its int32 seconds)."""
    check_stamps([int(t_ns)], 'header')
    sec, nanosec = ns_to_stamp(t_ns)
    return Time(sec=sec, nanosec=nanosec)


def pose_msg(position: ArrayLike, quaternion: ArrayLike) -> Pose:
    """(3,) metres and (4,) quaternion (x, y, z, w) -> geometry_msgs/Pose."""
    px, py, pz = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quaternion)
    return Pose(position=Point(x=px, y=py, z=pz), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def pose_stamped_msg(position: ArrayLike, quaternion: ArrayLike, frame_id: str,
                     t_ns: int) -> PoseStamped:
    return PoseStamped(header=Header(stamp=time_msg(t_ns), frame_id=frame_id),
                       pose=pose_msg(position, quaternion))


def path_msg(mean: ArrayLike, phases: ArrayLike, duration: float, start_ns: int, frame_id: str,
             fixed_orientation: ArrayLike = (0.0, 0.0, 0.0, 1.0)) -> Path:
    """
    Convert a predicted mean (T, 3 or 7) at ``phases`` to a nav_msgs/Path object.

    Layout: :func:`.cdr.prediction_path_cdr`.
    """
    return deserialize_message(
        prediction_path_cdr(mean, phases, duration, start_ns, frame_id, fixed_orientation), Path)


#: ~/progress layout: the label of its one dimension.
PROGRESS_LABEL = 'phase,duration_s,mode_weights'


def progress_msg(phase: float, duration: float, weights: ArrayLike) -> Float64MultiArray:
    """
    Return ~/progress: [phase, duration (s), mode weights...] as a std_msgs/Float64MultiArray.

    ``weights`` (C,) are in the model's component order.  No motion under way (``phase`` NaN):
    an empty array.  One dimension, labelled :data:`PROGRESS_LABEL`.
    """
    data = [] if math.isnan(phase) else [float(phase), float(duration),
                                         *(float(w) for w in weights)]
    return Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(
        label=PROGRESS_LABEL, size=len(data), stride=len(data))]), data=data)


def mode_ellipsoids(modes: Sequence[Tuple[ArrayLike, ArrayLike]], n_ellipsoids: int = 10,
                    n_sigma: float = N_SIGMA) -> List[Tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """
    Return each mode's n-sigma position ellipsoids at ``n_ellipsoids`` phases.

    The phases are spread evenly over its T phases.

    modes: list of (mean (T, D), cov (T, D, D)) in the world frame.  Returns, per
    mode, (centres (E, 3) m, diameters (E, 3) m, principal axes as rotations
    (E, 3, 3)); MessageError when a mean or covariance is not finite or not
    positive semi-definite.  Cheap (the quaternions are left to
    :func:`uncertainty_markers_cdr`), so a prediction can be checked with it before anything is
    published.
    """
    out = []
    for mean, cov in modes:
        mean, cov = np.asarray(mean, dtype=float), np.asarray(cov, dtype=float)
        picks = ellipsoid_phases(mean.shape[0], n_ellipsoids)
        check_finite(mean[picks, :3], 'uncertainty centres')
        out.append((mean[picks, :3], *ellipsoid_axes(cov[picks, :3, :3], n_sigma)))
    return out


@functools.lru_cache(maxsize=8)
def ellipsoid_phases(n_phases: int, n_ellipsoids: int) -> np.ndarray:
    """Return the indices (read-only) of ``n_ellipsoids`` phases evenly over ``n_phases``."""
    picks = np.unique(np.linspace(0, n_phases - 1, n_ellipsoids).round().astype(int))
    picks.setflags(write=False)
    return picks


def uncertainty_markers_cdr(per_mode: Sequence[Tuple[np.ndarray, np.ndarray, np.ndarray]],
                            start_ns: int, frame_id: str) -> bytes:
    """
    Serialize :func:`mode_ellipsoids` as a MarkerArray: a DELETEALL, then one SPHERE per ellipsoid.

    A colour per mode; marker ids count up over all modes in one namespace, so
    the DELETEALL removes every ellipsoid of the previous message.  Written
    straight to CDR (:func:`.cdr.marker_array_cdr`): filling ten Marker
    objects and converting them for publishing cost ~250 us, this ~70 us.
    """
    markers = [MarkerFields(UNCERTAINTY_NS, 0, Marker.ARROW, Marker.DELETEALL)]
    for m, (centres, diameters, rotations) in enumerate(per_mode):
        rgba = (*MODE_COLOURS[m % len(MODE_COLOURS)], UNCERTAINTY_ALPHA)
        for p, d, q in zip(centres.tolist(), diameters.tolist(),
                           rotation_quaternions(rotations).tolist()):
            markers.append(MarkerFields(UNCERTAINTY_NS, len(markers) - 1, Marker.SPHERE,
                                        Marker.ADD, (*p, *q), d, rgba))
    return marker_array_cdr(start_ns, frame_id, markers)


def via_point(pose_stamped: PoseStamped, phase: float, std: float, what: str) -> ViaPoint:
    """
    Return the position of a PoseStamped as a :class:`ViaPoint` at ``phase``.

    Isotropic ``std`` (m).
    """
    position = point_to_array(pose_stamped.pose.position)
    if not np.all(np.isfinite(position)):
        raise MessageError(f'{what}: position is not finite: {position.tolist()}')
    return ViaPoint(phase=float(phase), position=position, std=float(std))


def time_to_phase(t: float, duration: float, what: str) -> float:
    """Seconds from trajectory start -> phase in [0, 1] of a model lasting ``duration`` seconds."""
    if not 0.0 <= t <= duration:
        raise MessageError(
            f'{what}: time {t:.6g} s lies outside the trajectory [0, {duration:.6g}] s')
    return t / duration


def _frame_of(header_frame, fallback, frame_id, what):
    frame = header_frame or fallback
    if frame != frame_id:
        raise MessageError(
            f"{what}: frame_id {frame!r}, expected the object poses' frame {frame_id!r}")


def obstacles_from_markers(msg: MarkerArray, frame_id: str) -> List[Obstacle]:
    """
    Convert a visualization_msgs/MarkerArray of SPHERE markers to static obstacles.

    Markers with action ADD become a list of :class:`Obstacle`.

    Centre = marker pose position (m); radius = half the largest of scale.x/y/z
    (the bounding sphere of an ellipsoid marker, m).  DELETEALL markers are
    skipped, so an empty array or one DELETEALL clears the obstacles.  Every
    marker must be in ``frame_id``; anything else raises MessageError naming the marker.
    """
    out = []
    for i, m in enumerate(msg.markers):
        what = f'obstacle marker {i} (ns {m.ns!r}, id {m.id})'
        if m.action == Marker.DELETEALL:
            continue
        if m.type != Marker.SPHERE or m.action != Marker.ADD:
            raise MessageError(
                f'{what}: expected a SPHERE with action ADD, got type {m.type}, action {m.action}')
        _frame_of(m.header.frame_id, '', frame_id, what)
        radius = 0.5 * max(m.scale.x, m.scale.y, m.scale.z)
        out.append(
            Obstacle(point_to_array(m.pose.position), radius,
                     name=f'{m.ns}/{m.id}' if m.ns else str(m.id)))
    return out


def obstacles_from_pose_array(msg: Any, frame_id: str, radius: float) -> List[Obstacle]:
    """
    geometry_msgs/PoseArray -> list of static :class:`Obstacle`.

    One sphere of ``radius`` m per pose position.

    The PoseArray's frame_id must be ``frame_id``; orientations are ignored.
    """
    _frame_of(msg.header.frame_id, '', frame_id, 'obstacle PoseArray')
    return [
        Obstacle(point_to_array(p.position), radius, name=f'pose {i}')
        for i, p in enumerate(msg.poses)
    ]


def obstacle_markers_cdr(obstacles: Sequence[Obstacle], nearest: ArrayLike,
                         clearances: ArrayLike, margin: float, start_ns: int,
                         frame_id: str) -> bytes:
    """
    Serialize obstacles and their clearance as a MarkerArray.

    A DELETEALL, then per obstacle a SPHERE and a LINE_LIST.

    nearest (O, 3) m: the predicted mean's point closest to each obstacle;
    clearances (O,) m: its distance to the surface.  The line runs from the
    sphere's surface towards that point, green when the clearance is >=
    ``margin`` (m), red when shorter.
    """
    check_finite(nearest, 'obstacle clearance points')
    check_finite(clearances, 'obstacle clearances')
    markers = [MarkerFields(OBSTACLE_NS, 0, Marker.ARROW, Marker.DELETEALL)]
    for k, (o, p, gap) in enumerate(zip(obstacles, np.asarray(nearest, dtype=float), clearances)):
        diameter = 2.0 * o.radius
        markers.append(MarkerFields(OBSTACLE_NS, 2 * k, Marker.SPHERE, Marker.ADD,
                                    (*o.centre.tolist(), 0.0, 0.0, 0.0, 1.0),
                                    (diameter,) * 3, OBSTACLE_RGBA))
        direction = p - o.centre
        surface = o.centre + o.radius * direction / max(np.linalg.norm(direction), 1e-12)
        markers.append(MarkerFields(OBSTACLE_NS, 2 * k + 1, Marker.LINE_LIST, Marker.ADD,
                                    scale=(0.005, 0.0, 0.0),
                                    rgba=(*(CLEAR_RGB if gap >= margin else SHORT_RGB), 1.0),
                                    points=(surface, p)))
    return marker_array_cdr(start_ns, frame_id, markers)
