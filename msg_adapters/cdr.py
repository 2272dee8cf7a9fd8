"""Predictions straight to serialized ROS 2 messages (CDR, little endian) with numpy: nav_msgs/Path and PoseArray.

The predictor publishes the bytes (rclpy publishes serialized messages as
they are): building a 100-pose Path as Python message objects and converting
it for publishing costs ~1.5 ms, writing the CDR record array ~0.05 ms.

Layout (XCDR1 as used by ROS 2; alignment counted from after the 4-byte
encapsulation header): Header = int32 sec, uint32 nanosec, string frame_id
(uint32 length incl. NUL, bytes, NUL); sequence = uint32 count + elements;
float64 aligned to 8.  A PoseStamped element is a Header then a Pose (7
float64); each element ends 8-aligned, so every element after the first has
the same layout, and the first one differs only when it starts 4 bytes off.
Positions in metres, quaternions (x, y, z, w), stamps in integer nanoseconds.
"""

import struct

import numpy as np

from .arrays import MessageError, check_finite, check_stamps

ENCAPSULATION = b'\x00\x01\x00\x00'   # CDR_LE


def _align(offset, n):
    return (offset + n - 1) // n * n


def _string(s):
    raw = s.encode() + b'\0'
    return struct.pack('<I', len(raw)) + raw


def _header(t_ns, frame_id):
    check_stamps([int(t_ns)], 'header')
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return struct.pack('<iI', sec, nanosec) + _string(frame_id)


def _pad(buf, n):
    """``buf`` (payload bytes) zero-padded to the next multiple of ``n``."""
    return buf + b'\0' * (_align(len(buf), n) - len(buf))


def _pose_stamped_records(stamps_ns, poses, frame_id, start):
    """PoseStamped elements starting at payload offset ``start`` (4-aligned): bytes."""
    name = frame_id.encode() + b'\0'
    n_chars = len(name)

    def dtype(at):   # the element layout when it starts at payload offset `at`
        pose_at = _align(at + 12 + n_chars, 8) - at
        return np.dtype({'names': ['sec', 'nanosec', 'len', 'chars', 'pose'],
                         'formats': ['<i4', '<u4', '<u4', f'S{n_chars}', ('<f8', (7,))],
                         'offsets': [0, 4, 8, 12, pose_at], 'itemsize': pose_at + 56})

    sec, nanosec = np.divmod(np.asarray(stamps_ns, dtype=np.int64), 1_000_000_000)
    first, rest = dtype(start), dtype(_align(start, 8))
    parts = []
    for dt, sl in ((first, slice(0, 1)), (rest, slice(1, None))):
        rec = np.zeros(len(poses[sl]), dtype=dt)
        rec['sec'], rec['nanosec'], rec['len'], rec['chars'] = sec[sl], nanosec[sl], n_chars, name
        rec['pose'] = poses[sl]
        parts.append(rec.tobytes())
    return b''.join(parts)


def _poses(positions, quaternions, what):
    poses = np.hstack([np.asarray(positions, dtype=float), np.asarray(quaternions, dtype=float)])
    check_finite(poses, f'{what} poses')
    return poses


def path_cdr(stamps_ns, positions, quaternions, frame_id, header_ns):
    """Serialized nav_msgs/Path: pose k = positions[k] (m), quaternions[k] (x, y, z, w), stamped stamps_ns[k].

    Raises MessageError for a non-finite pose or a stamp a builtin_interfaces/Time cannot hold.
    """
    poses = _poses(positions, quaternions, 'Path')
    check_stamps(stamps_ns, 'Path pose')
    payload = _pad(_header(header_ns, frame_id), 4) + struct.pack('<I', len(poses))
    if len(poses):
        payload += _pose_stamped_records(stamps_ns, poses, frame_id, len(payload))
    return ENCAPSULATION + payload


def pose_array_cdr(positions, quaternions, frame_id, header_ns):
    """Serialized geometry_msgs/PoseArray of positions (N, 3) m and quaternions (N, 4) x, y, z, w (finite)."""
    poses = _poses(positions, quaternions, 'PoseArray')
    payload = _pad(_header(header_ns, frame_id), 4) + struct.pack('<I', len(poses))
    if len(poses):
        payload = _pad(payload, 8) + np.ascontiguousarray(poses, dtype='<f8').tobytes()
    return ENCAPSULATION + payload


# -- predictions ---------------------------------------------------------------------------------
def unit_quaternion(q, what='orientation'):
    """A (4,) unit quaternion (x, y, z, w), or MessageError naming ``what``."""
    q = np.asarray(q, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise MessageError(f'{what}: expected a unit quaternion [x, y, z, w], got {np.asarray(q).tolist()}')
    return q / np.linalg.norm(q)


def prediction_orientations(mean, fixed_orientation):
    """(T, 4) orientations of a predicted mean: the model's own when 7-D (normalised), else the fixed one."""
    mean = np.asarray(mean, dtype=float)
    if mean.shape[1] == 7:
        q = mean[:, 3:7]
        return q / np.linalg.norm(q, axis=1, keepdims=True)
    return np.broadcast_to(unit_quaternion(fixed_orientation, 'fixed orientation'), (mean.shape[0], 4))


def prediction_path_cdr(mean, phases, duration, start_ns, frame_id, fixed_orientation=(0.0, 0.0, 0.0, 1.0)):
    """Predicted mean (T, 3 or 7) at ``phases`` -> serialized nav_msgs/Path.

    Pose k is stamped ``start_ns + phases[k] * duration`` (seconds); the Path
    header carries ``start_ns``.  Orientation from the model when it has one
    (7-D), else ``fixed_orientation``.
    """
    stamps = start_ns + np.rint(np.asarray(phases, dtype=float) * duration * 1e9).astype(np.int64)
    mean = np.asarray(mean, dtype=float)
    return path_cdr(stamps, mean[:, :3], prediction_orientations(mean, fixed_orientation), frame_id, start_ns)


def prediction_pose_array_cdr(mean, start_ns, frame_id, fixed_orientation=(0.0, 0.0, 0.0, 1.0)):
    """Predicted mean (T, 3 or 7) -> serialized geometry_msgs/PoseArray (orientations as in the Path)."""
    mean = np.asarray(mean, dtype=float)
    return pose_array_cdr(mean[:, :3], prediction_orientations(mean, fixed_orientation), frame_id, start_ns)
