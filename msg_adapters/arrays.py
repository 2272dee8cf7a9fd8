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
ROS message fields -> numpy, for rclpy messages and rosbags message objects alike.

Both kinds of message expose the same attribute names (``pose.position.x``,
``transform.rotation.w``, ``header.stamp.sec``...), so these readers only use
attribute access and import neither rclpy nor any ROS message package: the
learner's bag path (:mod:`msg_adapters.bags`) runs in a process that never
imports rclpy.  Units: metres, seconds (or integer nanoseconds where the name
says ``ns``), quaternions as (x, y, z, w).
"""

from typing import Any, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike
from tp_promp_ros.core.demos import check_position
from tp_promp_ros.core.errors import FrameError
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.frames import matrix_to_quat
from tp_promp_ros.core.frames import RigidTransform

#: Standard deviations spanned by an uncertainty ellipsoid (semi-axis = N_SIGMA *
#: sqrt(eigenvalue)).
N_SIGMA = 2.0
#: Latest time a builtin_interfaces/Time can carry (int32 seconds: 2038-01-19T03:14:07Z), in
#: nanoseconds.
MAX_STAMP_NS = (2 ** 31 - 1) * 1_000_000_000 + 999_999_999
#: Nanoseconds per second.
NS_PER_S = 1_000_000_000


class MessageError(TPProMPError):
    """
    A ROS message cannot be used.

    The text names the message, the field and what was expected.
    """


def stamp_to_ns(stamp: Any) -> int:
    """Convert a builtin_interfaces/Time (any message with sec, nanosec) to integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(t_ns: Union[int, np.ndarray]) -> Tuple[Any, Any]:
    """
    Split integer nanoseconds into the (sec, nanosec) fields of a builtin_interfaces/Time.

    Parameters
    ----------
    t_ns : int or array of int, shape (N,)
        Nanoseconds since the epoch (or any time origin).

    Returns
    -------
    sec, nanosec : int, or arrays of int64, shape (N,)
        Floor division and remainder, so ``0 <= nanosec < 1e9`` also for negative times;
        the inverse of :func:`stamp_to_ns`.  Range checks are :func:`check_stamps`'.

    """
    if np.ndim(t_ns):
        return np.divmod(np.asarray(t_ns, dtype=np.int64), NS_PER_S)
    return divmod(int(t_ns), NS_PER_S)


def check_stamps(stamps_ns: ArrayLike, what: str) -> None:
    """
    Raise MessageError unless every stamp (ns) fits a builtin_interfaces/Time (0 .. MAX_STAMP_NS).

    Beyond int32 seconds a stamp would silently wrap to 1901 when serialized.
    """
    stamps = np.asarray(stamps_ns)
    if stamps.size and (stamps.min() < 0 or stamps.max() > MAX_STAMP_NS):
        bad = int(stamps.max() if stamps.max() > MAX_STAMP_NS else stamps.min())
        sec, nanosec = ns_to_stamp(bad)
        raise MessageError(
            f'{what}: stamp {sec}.{nanosec:09d} s lies outside what builtin_interfaces/Time holds '
            f'(0 .. {MAX_STAMP_NS // 10 ** 9} s: int32 seconds, 1970 to 2038-01-19)')


def check_finite(array: ArrayLike, what: str) -> None:
    """Raise MessageError unless every entry of ``array`` is finite (never publish a NaN)."""
    a = np.asarray(array, dtype=float)
    if not np.all(np.isfinite(a)):
        raise MessageError(
            f'{what}: not finite (first at index {np.argwhere(~np.isfinite(a))[0].tolist()})')


def point_to_array(p: Any) -> np.ndarray:
    """geometry_msgs Point or Vector3 -> (3,) metres."""
    return np.array([p.x, p.y, p.z], dtype=float)


def quaternion_to_array(q: Any) -> np.ndarray:
    """geometry_msgs Quaternion -> (4,) as (x, y, z, w)."""
    return np.array([q.x, q.y, q.z, q.w], dtype=float)


def pose_to_arrays(msg: Any) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return (position (3,) m, quaternion (4,) x, y, z, w) of a pose message.

    The message is a Pose, PoseStamped, Transform or TransformStamped.

    The message kind is recognised from its fields, so one reader serves the
    gripper topic whichever of the two stamped types it carries.
    """
    if hasattr(msg, 'pose'):
        msg = msg.pose
    elif hasattr(msg, 'transform'):
        msg = msg.transform
    if hasattr(msg, 'position'):
        return point_to_array(msg.position), quaternion_to_array(msg.orientation)
    if hasattr(msg, 'translation'):
        return point_to_array(msg.translation), quaternion_to_array(msg.rotation)
    raise MessageError(
        f'{type(msg).__name__} is not a Pose, PoseStamped, Transform or TransformStamped')


def pose_to_transform(msg: Any, name: str = 'pose') -> RigidTransform:
    """
    Return a pose message -> :class:`RigidTransform`.

    Raises FrameError on NaN or a non-unit quaternion, RangeError on a position beyond the core's
    accepted range.
    """
    return checked_transform(*pose_to_arrays(msg), name)


def checked_transform(position: np.ndarray, quaternion: np.ndarray,
                      name: str = 'pose') -> RigidTransform:
    """
    Return the :class:`RigidTransform` of a position (3,) m and quaternion (4,) (x, y, z, w).

    The errors of :func:`pose_to_transform`.
    """
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(quaternion))):
        raise FrameError(f'{name}: pose is not finite (position {position.tolist()}, '
                         f'orientation {quaternion.tolist()})')
    check_position(position, f'{name} position')
    return RigidTransform.from_pose(position, quaternion, name=name)


def path_to_arrays(path: Any) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Convert a nav_msgs/Path to arrays.

    Parameters
    ----------
    path : nav_msgs/Path
        Any object with the Path's fields (rclpy or rosbags message).

    Returns
    -------
    stamps_ns : array of int64, shape (N,)
        Pose stamps, nanoseconds.
    positions : array, shape (N, 3)
        Positions, metres.
    quaternions : array, shape (N, 4)
        Orientations (x, y, z, w).

    """
    stamps = np.array([stamp_to_ns(ps.header.stamp) for ps in path.poses], dtype=np.int64)
    positions = np.array([point_to_array(ps.pose.position) for ps in path.poses]).reshape(-1, 3)
    quaternions = np.array([quaternion_to_array(ps.pose.orientation)
                            for ps in path.poses]).reshape(-1, 4)
    return stamps, positions, quaternions


def ellipsoid_axes(covs: ArrayLike,
                   n_sigma: float = N_SIGMA) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the n-sigma ellipsoids of position covariances.

    Parameters
    ----------
    covs : array, shape (N, 3, 3)
        Position covariances, m^2.
    n_sigma : float
        Standard deviations a semi-axis spans.

    Returns
    -------
    diameters : array, shape (N, 3)
        Full axis lengths, metres.
    rotations : array, shape (N, 3, 3)
        Principal axes as proper rotations (columns).

    The principal axes are the eigenvectors (the rotations' columns, each made
    a proper rotation, det +1, by flipping its last axis when needed: that
    does not change the ellipsoid), each full axis 2 * n_sigma *
    sqrt(eigenvalue) long.  MessageError for a non-finite covariance or a
    clearly negative eigenvalue.

    """
    covs = np.asarray(covs, dtype=float)
    if covs.ndim != 3 or covs.shape[1:] != (3, 3) or not np.all(np.isfinite(covs)):
        raise MessageError(
            f'uncertainty: expected finite (N, 3, 3) position covariances, got shape {covs.shape}')
    eigval, eigvec = np.linalg.eigh(0.5 * (covs + np.swapaxes(covs, 1, 2)))
    worst = eigval[:, 0].min(initial=0.0)
    if worst < -1e-12 * max(1.0, eigval.max(initial=0.0)):
        raise MessageError(f'uncertainty: a covariance has a negative eigenvalue {worst:.3g}')
    eigvec[np.linalg.det(eigvec) < 0, :, 2] *= -1.0
    return 2.0 * n_sigma * np.sqrt(np.clip(eigval, 0.0, None)), eigvec


def rotation_quaternions(rotations: ArrayLike) -> np.ndarray:
    """Rotation matrices (N, 3, 3) -> unit quaternions (N, 4) x, y, z, w, with w >= 0."""
    return np.array([matrix_to_quat(R) for R in rotations], dtype=float).reshape(-1, 4)


def ellipsoids(covs: ArrayLike, n_sigma: float = N_SIGMA) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the n-sigma ellipsoids of position covariances (N, 3, 3) in m^2.

    See :func:`ellipsoid_axes`.

    Returns (diameters (N, 3) m, quaternions (N, 4) x, y, z, w), ready for a
    SPHERE marker's ``scale`` and ``pose.orientation``.
    """
    diameters, rotations = ellipsoid_axes(covs, n_sigma)
    return diameters, rotation_quaternions(rotations)
