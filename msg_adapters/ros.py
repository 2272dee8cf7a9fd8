"""numpy <-> rclpy messages (geometry_msgs, nav_msgs, visualization_msgs).

Poses both ways; predictions as a nav_msgs/Path object (the serialized
Path and PoseArray the predictor publishes come from :mod:`msg_adapters.cdr`)
and a visualization_msgs/MarkerArray of 2-sigma ellipsoids; Path messages
become via-points.  Positions in metres, times in seconds (``*_ns``: integer
nanoseconds), quaternions (x, y, z, w).
"""

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, TransformStamped, Vector3
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from tp_promp_ros.core.demos import ViaPoint

from .arrays import N_SIGMA, MessageError, ellipsoids, point_to_array, stamp_to_ns
from .cdr import prediction_path_cdr

#: Colour (r, g, b) of each mode's ellipsoids, cycled; alpha is UNCERTAINTY_ALPHA.
MODE_COLOURS = ((0.12, 0.47, 0.71), (1.0, 0.50, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16),
                (0.58, 0.40, 0.74), (0.55, 0.34, 0.29))
UNCERTAINTY_ALPHA = 0.35
UNCERTAINTY_NS = 'uncertainty'


def time_msg(t_ns):
    """Integer nanoseconds -> builtin_interfaces/Time."""
    t_ns = int(t_ns)
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def pose_msg(position, quaternion):
    """(3,) metres and (4,) quaternion (x, y, z, w) -> geometry_msgs/Pose."""
    px, py, pz = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quaternion)
    return Pose(position=Point(x=px, y=py, z=pz), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))


def pose_stamped_msg(position, quaternion, frame_id, t_ns):
    return PoseStamped(header=Header(stamp=time_msg(t_ns), frame_id=frame_id), pose=pose_msg(position, quaternion))


def transform_pose_msg(transform):
    """:class:`~tp_promp_ros.core.frames.RigidTransform` -> geometry_msgs/Pose."""
    return pose_msg(transform.b, transform.quaternion)


def transform_stamped_msg(transform, frame_id, child_frame_id, t_ns):
    """RigidTransform (pose of child in frame_id) -> geometry_msgs/TransformStamped."""
    (px, py, pz), (qx, qy, qz, qw) = transform.b.tolist(), transform.quaternion.tolist()
    msg = TransformStamped(header=Header(stamp=time_msg(t_ns), frame_id=frame_id), child_frame_id=child_frame_id)
    msg.transform.translation = Vector3(x=px, y=py, z=pz)
    msg.transform.rotation = Quaternion(x=qx, y=qy, z=qz, w=qw)
    return msg


def _fill_pose(pose, p, q):
    # Filling the default sub-messages in place is twice as fast as the keyword constructors,
    # which build a throw-away default for every field they are given.
    position, orientation = pose.position, pose.orientation
    position.x, position.y, position.z = p
    orientation.x, orientation.y, orientation.z, orientation.w = q
    return pose


def path_msg(mean, phases, duration, start_ns, frame_id, fixed_orientation=(0.0, 0.0, 0.0, 1.0)):
    """Predicted mean (T, 3 or 7) at ``phases`` -> nav_msgs/Path object (layout: :func:`.cdr.prediction_path_cdr`)."""
    return deserialize_message(prediction_path_cdr(mean, phases, duration, start_ns, frame_id, fixed_orientation), Path)


def uncertainty_markers(modes, start_ns, frame_id, n_ellipsoids=10, n_sigma=N_SIGMA):
    """Position uncertainty -> MarkerArray: a DELETEALL, then n-sigma ellipsoids at sampled phases.

    modes: list of (mean (T, D), cov (T, D, D)) in the world frame, one per
    mode of the prediction (one for a unimodal model); each mode gets its own
    colour.  ``n_ellipsoids`` samples are spread evenly over the T phases,
    first and last included.  Marker ids count up over all modes in one
    namespace, so the DELETEALL removes every ellipsoid of the previous message.
    """
    header = Header(stamp=time_msg(start_ns), frame_id=frame_id)
    markers = [Marker(header=header, ns=UNCERTAINTY_NS, action=Marker.DELETEALL)]
    for m, (mean, cov) in enumerate(modes):
        mean, cov = np.asarray(mean, dtype=float), np.asarray(cov, dtype=float)
        rgb = MODE_COLOURS[m % len(MODE_COLOURS)]
        picks = np.unique(np.linspace(0, mean.shape[0] - 1, n_ellipsoids).round().astype(int))
        diameters, quats = ellipsoids(cov[picks, :3, :3], n_sigma)
        for p, d, q in zip(mean[picks, :3].tolist(), diameters.tolist(), quats.tolist()):
            marker = Marker()
            marker.header = header
            marker.ns, marker.id = UNCERTAINTY_NS, len(markers) - 1
            marker.type, marker.action = Marker.SPHERE, Marker.ADD
            _fill_pose(marker.pose, p, q)
            marker.scale.x, marker.scale.y, marker.scale.z = d
            colour = marker.color
            colour.r, colour.g, colour.b = rgb
            colour.a = UNCERTAINTY_ALPHA
            markers.append(marker)
    return MarkerArray(markers=markers)


def via_point(pose_stamped, phase, std, what):
    """The position of a PoseStamped as a :class:`ViaPoint` at ``phase`` with isotropic ``std`` (m)."""
    position = point_to_array(pose_stamped.pose.position)
    if not np.all(np.isfinite(position)):
        raise MessageError(f'{what}: position is not finite: {position.tolist()}')
    return ViaPoint(phase=float(phase), position=position, std=float(std))


def via_point_time(pose_stamped):
    """Seconds from trajectory start carried in a via-point's header.stamp."""
    return stamp_to_ns(pose_stamped.header.stamp) / 1e9


def via_points_from_path(path, frame_id, duration, std):
    """nav_msgs/Path -> list of :class:`ViaPoint` (positions only; orientations are not constrained).

    Each pose is a via-point; its header.stamp is the time from trajectory
    start (seconds, 0 .. ``duration``); its header.frame_id, or the Path's when
    empty, must equal ``frame_id``.  An empty Path gives an empty list.
    Raises MessageError naming the offending pose.
    """
    out = []
    for i, ps in enumerate(path.poses):
        what = f'via-point {i}'
        frame = ps.header.frame_id or path.header.frame_id
        if frame != frame_id:
            raise MessageError(f'{what}: frame_id {frame!r}, expected the object poses\' frame {frame_id!r}')
        out.append(via_point(ps, time_to_phase(via_point_time(ps), duration, what), std, what))
    return out


def time_to_phase(t, duration, what):
    """Seconds from trajectory start -> phase in [0, 1] of a model lasting ``duration`` seconds."""
    if not 0.0 <= t <= duration:
        raise MessageError(f'{what}: time {t:.6g} s lies outside the trajectory [0, {duration:.6g}] s')
    return t / duration

