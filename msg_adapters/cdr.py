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
Serialized ROS 2 messages (CDR) <-> numpy, without Python message objects.

Out: predictions as nav_msgs/Path and PoseArray (little endian).  In:
geometry_msgs/PoseStamped (either byte order).

visualization_msgs/MarkerArray likewise (no texture, mesh or text used).

The predictor publishes the bytes (rclpy publishes serialized messages as
they are): building a 100-pose Path as Python message objects and converting
it for publishing costs ~1.5 ms, writing the CDR record array ~0.05 ms.  It
subscribes to object poses raw for the same reason: rclpy's conversion to a
PoseStamped object costs ~25 us (six Python objects), reading the fields
from the bytes ~1 us.

Layout (XCDR1 as used by ROS 2; alignment counted from after the 4-byte
encapsulation header): Header = int32 sec, uint32 nanosec, string frame_id
(uint32 length incl. NUL, bytes, NUL); sequence = uint32 count + elements;
float64 aligned to 8.  A PoseStamped element is a Header then a Pose (7
float64); each element ends 8-aligned, so every element after the first has
the same layout, and the first one differs only when it starts 4 bytes off.
Positions in metres, quaternions (x, y, z, w), stamps in integer nanoseconds.
"""

import functools
import struct
from typing import NamedTuple, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike

from .arrays import check_finite
from .arrays import check_stamps
from .arrays import MessageError
from .arrays import NS_PER_S
from .arrays import ns_to_stamp

ENCAPSULATION = b'\x00\x01\x00\x00'   # CDR_LE
#: Byte-order character of struct per encapsulation kind (the first two bytes): CDR_BE, CDR_LE.
BYTE_ORDER = {b'\x00\x00': '>', b'\x00\x01': '<'}


def _align(offset, n):
    return (offset + n - 1) // n * n


def _string(s):
    raw = s.encode() + b'\0'
    return struct.pack('<I', len(raw)) + raw


def _header(t_ns, frame_id):
    check_stamps([int(t_ns)], 'header')
    sec, nanosec = ns_to_stamp(t_ns)
    return struct.pack('<iI', sec, nanosec) + _string(frame_id)


def _pad(buf, n):
    """``buf`` (payload bytes) zero-padded to the next multiple of ``n``."""
    return buf + b'\0' * (_align(len(buf), n) - len(buf))


@functools.lru_cache(maxsize=16)
def _pose_stamped_templates(frame_id, start, n):
    """
    Return PoseStamped record arrays (first element, the rest) for ``n`` poses at ``start``.

    The frame_id is filled in; read-only, cached: the layout depends only on
    the frame_id, the count and where the first element starts.
    """
    name = frame_id.encode() + b'\0'
    n_chars = len(name)

    def dtype(at):   # the element layout when it starts at payload offset `at`
        pose_at = _align(at + 12 + n_chars, 8) - at
        return np.dtype({'names': ['sec', 'nanosec', 'len', 'chars', 'pose'],
                         'formats': ['<i4', '<u4', '<u4', f'S{n_chars}', ('<f8', (7,))],
                         'offsets': [0, 4, 8, 12, pose_at], 'itemsize': pose_at + 56})

    templates = []
    for dt, count in ((dtype(start), min(n, 1)), (dtype(_align(start, 8)), max(n - 1, 0))):
        rec = np.zeros(count, dtype=dt)
        rec['len'], rec['chars'] = n_chars, name
        rec.setflags(write=False)
        templates.append(rec)
    return templates


def _pose_stamped_records(stamps_ns, poses, frame_id, start):
    """Serialize PoseStamped elements starting at payload offset ``start`` (4-aligned)."""
    sec, nanosec = ns_to_stamp(np.asarray(stamps_ns, dtype=np.int64))
    parts = []
    for template, sl in zip(_pose_stamped_templates(frame_id, start, len(poses)),
                            (slice(0, 1), slice(1, None))):
        # from the template's bytes: copy() leaves the padding between fields uninitialised
        rec = np.frombuffer(bytearray(template.tobytes()), dtype=template.dtype)
        rec['sec'], rec['nanosec'], rec['pose'] = sec[sl], nanosec[sl], poses[sl]
        parts.append(rec.tobytes())
    return b''.join(parts)


def _poses(positions, quaternions, what):
    poses = np.hstack([np.asarray(positions, dtype=float), np.asarray(quaternions, dtype=float)])
    check_finite(poses, f'{what} poses')
    return poses


def _path_bytes(stamps_ns, poses, frame_id, header_ns):
    payload = _pad(_header(header_ns, frame_id), 4) + struct.pack('<I', len(poses))
    if len(poses):
        payload += _pose_stamped_records(stamps_ns, poses, frame_id, len(payload))
    return ENCAPSULATION + payload


def _pose_array_bytes(poses, frame_id, header_ns):
    payload = _pad(_header(header_ns, frame_id), 4) + struct.pack('<I', len(poses))
    if len(poses):
        payload = _pad(payload, 8) + np.ascontiguousarray(poses, dtype='<f8').tobytes()
    return ENCAPSULATION + payload


class MarkerFields(NamedTuple):
    """
    The fields of a visualization_msgs/Marker that :func:`marker_array_cdr` writes.

    pose: position (m) and quaternion (x, y, z, w), 7 floats; scale: 3 floats (m);
    rgba: 4 floats; points: (x, y, z) m each.  Every other field is its default
    (zero lifetime, not frame-locked, no colors, texture, uv, text or mesh).
    """

    ns: str
    id: int
    type: int
    action: int
    pose: Sequence[float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    scale: Sequence[float] = (0.0, 0.0, 0.0)
    rgba: Sequence[float] = (0.0, 0.0, 0.0, 0.0)
    points: Sequence[Sequence[float]] = ()


def _empty_marker_tail():
    """
    Return the bytes of a Marker from ``colors`` on, all defaults, starting 4-aligned.

    colors[], texture_resource, texture (CompressedImage: header, format,
    data[]), uv_coordinates[], text, mesh_resource, mesh_file (filename,
    data[]), mesh_use_embedded_materials.  Nothing in it aligns beyond 4, so
    the bytes are the same wherever (4-aligned) it starts.
    """
    empty_string, empty_seq = _string(''), struct.pack('<I', 0)
    fields = [empty_seq, empty_string, struct.pack('<iI', 0, 0), empty_string, empty_string,
              empty_seq, empty_seq, empty_string, empty_string, empty_string, empty_seq]
    out = b''
    for f in fields:
        out = _pad(out, 4) + f
    return out + b'\0'   # mesh_use_embedded_materials = false


_MARKER_TAIL = _empty_marker_tail()


def marker_array_cdr(stamp_ns: int, frame_id: str, markers: Sequence[MarkerFields]) -> bytes:
    """
    Serialize a visualization_msgs/MarkerArray whose markers share one header.

    Parameters
    ----------
    stamp_ns : int
        Header stamp of every marker, nanoseconds.
    frame_id : str
        Header frame of every marker.
    markers : sequence of MarkerFields
        The markers, in order.

    Returns
    -------
    bytes
        The CDR message.

    Raises MessageError for a stamp a builtin_interfaces/Time cannot hold.

    """
    header = _header(stamp_ns, frame_id)
    out = bytearray(struct.pack('<I', len(markers)))
    for m in markers:
        for part, align in ((header, 4), (_string(m.ns), 4),
                            (struct.pack('<iii', m.id, m.type, m.action), 4),
                            (struct.pack('<10d', *m.pose, *m.scale), 8),
                            # color (float32), lifetime (0 s), frame_locked (false)
                            (struct.pack('<4fiI?', *m.rgba, 0, 0, False), 1),
                            (struct.pack('<I', len(m.points)), 4)):
            out += bytes(_align(len(out), align) - len(out)) + part
        if len(m.points):
            out += bytes(_align(len(out), 8) - len(out))
            out += np.asarray(m.points, dtype='<f8').tobytes()
        out += _MARKER_TAIL
    return ENCAPSULATION + bytes(out)


def pose_stamped_from_cdr(
        raw: bytes, what: str = 'pose',
        transform: bool = False) -> Tuple[int, str, np.ndarray, np.ndarray]:
    """
    Read a serialized geometry_msgs/PoseStamped (as a raw subscription delivers it).

    Parameters
    ----------
    raw : bytes
        The CDR message, encapsulation header included (little or big endian).
    what : str
        Name of the message in errors.
    transform : bool
        A geometry_msgs/TransformStamped instead: its child_frame_id is skipped, its
        translation and rotation are the position and quaternion.

    Returns
    -------
    stamp_ns : int
        Header stamp, nanoseconds.
    frame_id : str
        Header frame_id.
    position : array, shape (3,)
        Metres, as sent (not checked finite).
    quaternion : array, shape (4,)
        (x, y, z, w), as sent.

    Raises MessageError for an unknown encapsulation, a truncated message or a
    frame_id that is not UTF-8.

    """
    kind = 'TransformStamped' if transform else 'PoseStamped'
    order = BYTE_ORDER.get(bytes(raw[:2]))
    if order is None:
        raise MessageError(f'{what}: not a plain CDR {kind} (encapsulation '
                           f'{bytes(raw[:4]).hex()}, expected 00010000 or 00000000)')
    payload = memoryview(raw)[4:]
    if len(payload) < 12:
        raise MessageError(f'{what}: serialized {kind} truncated ({len(raw)} bytes)')
    sec, nanosec, n_chars = struct.unpack_from(order + 'iII', payload)
    pose_at = _align(12 + n_chars, 8)
    if transform and len(payload) >= _align(12 + n_chars, 4) + 4:  # child_frame_id, then it
        child_at = _align(12 + n_chars, 4)
        pose_at = _align(child_at + 4 + struct.unpack_from(order + 'I', payload, child_at)[0], 8)
    if n_chars < 1 or len(payload) < pose_at + 56:
        raise MessageError(f'{what}: serialized {kind} truncated ({len(raw)} bytes, '
                           f'frame_id length {n_chars})')
    try:
        frame_id = bytes(payload[12:12 + n_chars - 1]).decode()
    except UnicodeDecodeError as exc:
        raise MessageError(f'{what}: frame_id is not UTF-8 ({exc})') from None
    pose = np.frombuffer(payload, dtype=order + 'f8', count=7, offset=pose_at).astype(float)
    return sec * NS_PER_S + nanosec, frame_id, pose[:3], pose[3:]


# -- predictions ---------------------------------------------------------------------------------
def unit_quaternion(q: ArrayLike, what: str = 'orientation') -> np.ndarray:
    """Return a (4,) unit quaternion (x, y, z, w), or MessageError naming ``what``."""
    q = np.asarray(q, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 1e-3:
        raise MessageError(
            f'{what}: expected a unit quaternion [x, y, z, w], got {np.asarray(q).tolist()}')
    return q / np.linalg.norm(q)


def prediction_orientations(mean: ArrayLike, fixed_orientation: ArrayLike) -> np.ndarray:
    """
    Return the orientations of a predicted mean.

    Parameters
    ----------
    mean : array, shape (T, 3) or (T, 7)
        Predicted states; 7-D ones carry a quaternion (x, y, z, w) after the position.
    fixed_orientation : array, shape (4,)
        Unit quaternion (x, y, z, w) used for every pose of a 3-D mean.

    Returns
    -------
    array, shape (T, 4)
        The model's own quaternions, normalised, when 7-D, else ``fixed_orientation``.

    """
    mean = np.asarray(mean, dtype=float)
    if mean.shape[1] == 7:
        q = mean[:, 3:7]
        return q / np.linalg.norm(q, axis=1, keepdims=True)
    return np.broadcast_to(unit_quaternion(fixed_orientation, 'fixed orientation'),
                           (mean.shape[0], 4))


def prediction_cdr(mean: ArrayLike, phases: ArrayLike, duration: float, start_ns: int,
                   frame_id: str,
                   fixed_orientation: ArrayLike = (0.0, 0.0, 0.0, 1.0)) -> Tuple[bytes, bytes]:
    """
    Serialize a predicted mean at ``phases`` as a nav_msgs/Path and a geometry_msgs/PoseArray.

    Parameters
    ----------
    mean : array, shape (T, 3) or (T, 7)
        Predicted positions (m), with quaternions (x, y, z, w) when 7-D.
    phases : array, shape (T,)
        Phase of each row in [0, 1].
    duration : float
        Seconds from phase 0 to phase 1.
    start_ns : int
        Stamp of phase 0 and of both headers, nanoseconds.
    frame_id : str
        Frame of both messages.
    fixed_orientation : array, shape (4,)
        Orientation (x, y, z, w) of every pose of a 3-D mean.

    Returns
    -------
    path, pose_array : bytes
        The CDR messages with the same poses; Path pose k is stamped
        ``start_ns + phases[k] * duration``.  The poses are built and checked
        once for both.

    Raises MessageError for a non-finite pose or a stamp a builtin_interfaces/Time cannot hold.

    """
    mean = np.asarray(mean, dtype=float)
    stamps = start_ns + np.rint(np.asarray(phases, dtype=float) * duration * 1e9).astype(np.int64)
    poses = _poses(mean[:, :3], prediction_orientations(mean, fixed_orientation), 'Path')
    check_stamps(stamps, 'Path pose')
    return (_path_bytes(stamps, poses, frame_id, start_ns),
            _pose_array_bytes(poses, frame_id, start_ns))


def prediction_path_cdr(mean: ArrayLike, phases: ArrayLike, duration: float, start_ns: int,
                        frame_id: str,
                        fixed_orientation: ArrayLike = (0.0, 0.0, 0.0, 1.0)) -> bytes:
    """Serialize a predicted mean at ``phases`` as a nav_msgs/Path: see :func:`prediction_cdr`."""
    return prediction_cdr(mean, phases, duration, start_ns, frame_id, fixed_orientation)[0]
