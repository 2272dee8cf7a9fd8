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
ROS 2 bags (sqlite3 and mcap) <-> demonstrations, with ``rosbags`` only.

No rclpy, no ROS message packages.

Reading (the learner): one recording per bag, as a
:class:`~tp_promp_ros.core.preprocess.RawDemo` for the preprocessing pipeline
(:func:`read_raw_bag`) or as the demo itself (:func:`read_demo_bag`).  The
gripper trajectory comes from one topic (geometry_msgs/PoseStamped or
TransformStamped), each task frame's pose from its own PoseStamped topic.
Times are the messages' header stamps, relative to the first gripper stamp,
in seconds.

Motion start: the first gripper sample further than ``motion_threshold``
metres from the first gripper pose.  The pose of an object in a demo is the
robust average of its messages stamped before that instant (the object may be
carried afterwards): the coordinate-wise median position, and the normalised
coordinate-wise median of the quaternions after putting them all in the
hemisphere of their mean (so one outlier cannot drag either).

Writing (tests, sample data): :func:`demo_bag_messages` turns a
:class:`~tp_promp_ros.core.demos.Demo` into the messages of a recorded demo,
:func:`scene_stream_messages` a sequence of object scenes into a recorded
object-pose stream, and :func:`write_bag` stores messages in either storage.
"""

from dataclasses import replace
from pathlib import Path
import re
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike
from rosbags.rosbag2 import Reader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer
from rosbags.typesys import get_typestore
from rosbags.typesys import Stores
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.demos import run_stamps
from tp_promp_ros.core.errors import DemoError
from tp_promp_ros.core.errors import FrameError
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.frames import continuous_quaternions
from tp_promp_ros.core.frames import quat_multiply
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.preprocess import RawDemo

from . import default_pose_topic
from .arrays import MessageError
from .arrays import ns_to_stamp
from .cdr import pose_stamped_from_cdr
from .logtext import printable

TYPESTORE = get_typestore(Stores.ROS2_KILTED)
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
TRANSFORM_STAMPED = 'geometry_msgs/msg/TransformStamped'
GRIPPER_TYPES = (POSE_STAMPED, TRANSFORM_STAMPED)
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
#: Default first stamp of written bags (2023-11-14), nanoseconds since the epoch.
START_NS = 1_700_000_000 * 1_000_000_000
#: Most messages read from one bag on the gripper and object topics, checked on the metadata's
#: counts before reading: kept as arrays (68 bytes each), 5e6 take 340 MB.
MAX_MESSAGES = 5_000_000
#: The data files of a recording (mcap, sqlite3), which a bag directory lists in its metadata.yaml.
RECORDING_FILES = ('*.mcap', '*.db3')


class BagError(TPProMPError):
    """A bag cannot give a demo; the message names the bag and the reason."""

    def __init__(self, bag, problem):
        self.bag = bag
        super().__init__(f'bag {bag!r}: {problem}')


def find_bags(path: Union[str, Path]) -> List[Path]:
    """
    Return the bags under ``path``.

    ``[path]`` if it is a bag (holds a metadata.yaml), else its non-hidden
    subdirectories in natural order (:func:`natural_key`: demo_2 before demo_10), after
    ``path`` itself if it holds recording files without a metadata.yaml (what a killed
    ``ros2 bag record`` leaves).

    A subdirectory that is not a valid bag is still returned, so reading it
    reports the problem under its name instead of silently ignoring it.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(str(path),
                       'bag path is not a directory (expected a bag or a directory of bags)')
    if (path / 'metadata.yaml').is_file():
        return [path]
    subdirs = sorted((p for p in path.iterdir() if p.is_dir() and not p.name.startswith('.')),
                     key=natural_key)
    return ([path] if _recording_files(path) else []) + subdirs


def natural_key(path: Path) -> Tuple[List[Union[str, int]], str]:
    """
    Return the sort key of a bag's name with its digit runs as numbers: demo_2 before demo_10.

    The order a person numbers recordings in, which the demos keep (fit, logs, reports); the
    name itself breaks ties (demo_01, demo_1).  Text and numbers alternate from a text part,
    so two keys compare part by part without mixing types.
    """
    return [int(p) if k % 2 else p for k, p in enumerate(re.split(r'(\d+)', path.name))], path.name


def _recording_files(path):
    """Return the names of the recording files (:data:`RECORDING_FILES`) in ``path``, sorted."""
    return sorted(p.name for pattern in RECORDING_FILES for p in path.glob(pattern))


# -- reading -------------------------------------------------------------------------------------
class _Poses:
    """
    One topic's decoded messages as arrays, grown as they come (no message objects kept).

    ``stamps`` (n,) int64 ns, ``poses`` (n, 7) position m + quaternion (x, y, z, w),
    ``frame`` (n,) index into ``frame_ids`` (the distinct header frame ids, in order seen).
    """

    def __init__(self, capacity):
        self.n = 0
        self.stamps = np.empty(capacity, dtype=np.int64)
        self.poses = np.empty((capacity, 7))
        self.frame = np.empty(capacity, dtype=np.int32)
        self.frame_ids = {}

    def add(self, stamp_ns, frame_id, position, quaternion):
        if self.n == len(self.stamps):  # the metadata's count was short: grow by half
            grow = max(16, self.n // 2)
            self.stamps = np.concatenate([self.stamps, np.empty(grow, dtype=np.int64)])
            self.poses = np.concatenate([self.poses, np.empty((grow, 7))])
            self.frame = np.concatenate([self.frame, np.empty(grow, dtype=np.int32)])
        i = self.n
        self.stamps[i] = stamp_ns
        self.poses[i, :3], self.poses[i, 3:] = position, quaternion
        self.frame[i] = self.frame_ids.setdefault(frame_id, len(self.frame_ids))
        self.n += 1

    def trimmed(self):
        """Return the arrays cut to the messages read: (stamps, poses, frame, frame_ids list)."""
        n = self.n
        return self.stamps[:n], self.poses[:n], self.frame[:n], list(self.frame_ids)


def _decode(name, raw, msgtype, what):
    """
    Return (stamp ns, frame_id, position (3,), quaternion (4,)) of one serialized message.

    ``what``, its topic and index, names it in the BagError of one that cannot be read.  Either
    type by the raw CDR reader (the predictor's too): 4.5 us a message, rosbags' objects 9.8 us.
    """
    try:
        return pose_stamped_from_cdr(raw, what, transform=msgtype == TRANSFORM_STAMPED)
    except MessageError as exc:
        raise BagError(name, str(exc)) from None


def _read_poses(path, gripper_topic, object_topics):
    """
    Decode the bag.

    (gripper, {frame: object}) as :class:`_Poses` arrays; at most MAX_MESSAGES in all.
    """
    name = Path(path).name
    if not (path / 'metadata.yaml').is_file() and (files := _recording_files(path)):
        raise BagError(name, f'holds a recording ({printable(", ".join(files))}) but no '
                             'metadata.yaml (run `ros2 bag reindex` on it)')
    with Reader(path) as reader:
        conns = {c.topic: c for c in reader.connections}
        wanted = [gripper_topic, *object_topics.values()]
        missing = [t for t in wanted if t not in conns]
        if missing:
            raise BagError(name, f'missing topic(s) {missing}; the bag has {sorted(conns)}')
        if conns[gripper_topic].msgtype not in GRIPPER_TYPES:
            raise BagError(
                name, f'gripper topic {gripper_topic!r} has type '
                f'{printable(conns[gripper_topic].msgtype)}, '
                f'expected one of {list(GRIPPER_TYPES)}')
        for frame, topic in object_topics.items():
            if conns[topic].msgtype != POSE_STAMPED:
                raise BagError(name, f'{frame} topic {topic!r} has type '
                                     f'{printable(conns[topic].msgtype)}, expected {POSE_STAMPED}')
        counts = {t: conns[t].msgcount for t in wanted}
        if sum(counts.values()) > MAX_MESSAGES:
            raise BagError(name, _too_many(sum(counts.values()), ' by its metadata'))
        rows = {t: _Poses(max(counts[t], 0)) for t in dict.fromkeys(wanted)}
        read = 0
        for conn, _, raw in reader.messages(connections=[conns[t] for t in rows]):
            read += 1
            if read > MAX_MESSAGES:  # the metadata understated the count
                raise BagError(name, _too_many(f'more than {read - 1}', ''))
            topic_rows = rows[conn.topic]
            topic_rows.add(*_decode(name, raw, conn.msgtype,
                                    f'{conn.topic!r} message {topic_rows.n}'))
    return rows[gripper_topic], {f: rows[t] for f, t in object_topics.items()}


def _too_many(count, how):
    return (f'{count} messages on the gripper and object topics{how}, more than the '
            f'{MAX_MESSAGES} a bag may hold (MAX_MESSAGES: one recording, '
            f'{MAX_MESSAGES // 1000} s of gripper poses at 1 kHz)')


def _align_hemisphere(quaternions, reference):
    q = np.asarray(quaternions, dtype=float)
    return np.where((q @ reference)[:, None] < 0, -q, q)


def mean_quaternion(quaternions: ArrayLike) -> np.ndarray:
    """
    Markley's average of unit quaternions (x, y, z, w).

    Sign-agnostic, the principal eigenvector of sum q q^T.
    """
    q = np.asarray(quaternions, dtype=float)
    _, vecs = np.linalg.eigh(q.T @ q)
    mean = vecs[:, -1]
    return mean if mean[3] >= 0 else -mean


def robust_pose(positions: ArrayLike, quaternions: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the robust average pose of repeated measurements.

    Parameters
    ----------
    positions : array, shape (N, 3)
        Measured positions, metres.
    quaternions : array, shape (N, 4)
        Measured unit quaternions (x, y, z, w), either sign.

    Returns
    -------
    position : array, shape (3,)
        Median position, metres.
    quaternion : array, shape (4,)
        Median of the quaternions brought to one hemisphere, normalised.

    """
    positions = np.asarray(positions, dtype=float)
    q = _align_hemisphere(quaternions, mean_quaternion(quaternions))
    q_med = np.median(q, axis=0)
    return np.median(positions, axis=0), q_med / np.linalg.norm(q_med)


def motion_start_ns(stamps_ns: ArrayLike, positions: ArrayLike,
                    threshold: float) -> Optional[int]:
    """
    Return the stamp of the first sample further than ``threshold`` from the first one.

    Parameters
    ----------
    stamps_ns : array of int, shape (T,)
        Sample stamps, nanoseconds.
    positions : array, shape (T, 3)
        Gripper positions, metres.
    threshold : float
        Displacement (m) that marks the motion start.

    Returns
    -------
    int or None
        The stamp, or None if the gripper never moves that far.

    """
    moved = np.linalg.norm(np.asarray(positions) - positions[0], axis=1) > threshold
    return int(stamps_ns[int(np.argmax(moved))]) if moved.any() else None


def _decoded_poses(path, name, gripper_topic, object_topics):
    """Return :func:`_read_poses` of the bag, every failure while reading it a BagError."""
    try:
        return _read_poses(Path(path), gripper_topic, object_topics)
    except BagError:
        raise
    except FileNotFoundError as exc:
        raise BagError(name, f'not a bag: {printable(exc)}') from None
    except MemoryError:
        raise BagError(name, 'ran out of memory reading it (MemoryError)') from None
    # rosbags and its storage libraries raise whatever a damaged file provokes (ReaderError,
    # OverflowError, UnicodeDecodeError, struct.error, KeyError, ...): each is this bag's problem.
    except Exception as exc:
        raise BagError(
            name, f'unreadable bag ({type(exc).__name__}: {printable(exc)})') from None


def _sample_at(stamps, i):
    """Return 'sample i (t = ... s)': sample ``i``, its time from the first of stamps (T,) ns."""
    return f'sample {i} (t = {(stamps[i] - stamps[0]) / 1e9:.3f} s)'


def _gripper_arrays(name, gripper, gripper_topic):
    """
    Return the gripper's stamps (T,) ns, positions (T, 3) m and quaternions (T, 4).

    BagError unless there is one, every one is finite and all share the first one's frame_id.
    """
    stamps, poses, frame, frame_ids = gripper.trimmed()
    if not len(stamps):
        raise BagError(name, f'no messages on gripper topic {gripper_topic!r}')
    bad = ~np.all(np.isfinite(poses), axis=1)
    if bad.any():
        raise BagError(name, f'gripper pose on {gripper_topic!r} is not finite at '
                             f'{_sample_at(stamps, int(np.argmax(bad)))}')
    if len(frame_ids) > 1:  # frame_ids in the order seen: the first sample's is 0
        i = int(np.argmax(frame != 0))
        raise BagError(name, f'gripper pose on {gripper_topic!r} is in frame '
                             f'{frame_ids[frame[i]]!r} at {_sample_at(stamps, i)}, the samples '
                             f'before it in {frame_ids[0]!r}')
    return stamps, poses[:, :3], poses[:, 3:]


def _object_pose(name, frame, topic, rows, start, at, world):
    """Return the robust pose of ``frame`` from its messages stamped before ``start`` (ns)."""
    stamps, poses, frame_index, frame_ids = rows.trimmed()
    before = stamps < start
    if not before.any():
        raise BagError(name, f'no {frame} pose on {topic!r} before the motion starts {at}')
    other = sorted({frame_ids[i] for i in np.unique(frame_index[before])} - {world})
    if other:
        raise BagError(
            name, f'{frame} poses on {topic!r} are in frame(s) {other}, the gripper in {world!r}')
    if not np.all(np.isfinite(poses[before])):
        raise BagError(name, f'{frame} pose on {topic!r} is not finite before the motion starts')
    # a quaternion of norm 0 is a tracker's "lost it": that message has no pose to average
    seen = before & np.any(poses[:, 3:], axis=1)
    if not seen.any():
        raise BagError(name, f'{frame} pose on {topic!r}: every quaternion before the motion '
                             f'starts {at} has norm 0, expected a unit quaternion (x, y, z, w)')
    p, q = poses[seen, :3], poses[seen, 3:]
    try:
        return RigidTransform.from_pose(*robust_pose(p, q), name=f'{printable(name)} {frame}')
    except FrameError as exc:
        raise BagError(name, str(exc)) from None


def read_raw_bag(path: Union[str, Path], gripper_topic: str, object_topics: Dict[str, str],
                 motion_threshold: float = 0.01, orientation: bool = False,
                 sample_rate: float = 0.0) -> RawDemo:
    """
    Return the whole recording of one bag as a :class:`RawDemo` named after the bag directory.

    path:             a bag directory (metadata.yaml + sqlite3 or mcap file).
    gripper_topic:    PoseStamped or TransformStamped topic of the gripper.
    object_topics:    frame name -> PoseStamped topic of that object.
    motion_threshold: metres of gripper displacement that mark the motion start;
                      each object's pose is the robust average of its messages before it.
    orientation:      states (T, 7) position + quaternion (x, y, z, w), made
                      sign-continuous; else (T, 3) positions.
    sample_rate:      Hz; 0: the gripper's times are its header stamps; > 0: the rate the
                      gripper's tracker sampled at, message i of the bag at i / sample_rate s,
                      its stamp read for the order and the motion start only.

    Times (s) from the first gripper stamp; nothing is cropped; repeated
    stamps are merged into one sample each (the core's one rule,
    :func:`~tp_promp_ros.core.demos.merge_repeated_stamps`), the count in
    ``merged``; with ``sample_rate`` every message is a sample at its own instant, for
    recordings whose stamps are not their sample times (an export that re-stamped a fixed-rate
    tracker's samples, a clock coarser than its rate).  Raises :class:`BagError` (unreadable
    bag or message, missing topic, wrong type, NaN, an object quaternion 0, mixed frame ids, no
    object pose before the motion) or
    :class:`~tp_promp_ros.core.errors.DemoError` (too short, decreasing
    stamps), both naming the bag.
    """
    name = Path(path).name
    gripper, objects = _decoded_poses(path, name, gripper_topic, object_topics)
    stamps, positions, quats = _gripper_arrays(name, gripper, gripper_topic)
    if orientation:
        quats = continuous_quaternions(quats)
    states = np.hstack([positions, quats]) if orientation else positions
    # the demo's name is logged, reported and saved: escaped once here (see printable)
    times = (stamps - stamps[0]) / 1e9
    if sample_rate > 0:
        run_stamps(times, printable(name))  # the order: a stamp truly back in time refused
        with np.errstate(over='ignore'):  # a rate so small the times overflow: refused below
            times = np.arange(len(times)) / sample_rate
    try:
        trajectory = Demo(times, states, {}, printable(name))
    except DemoError as exc:
        if sample_rate > 0:  # its times are the rate's, not the recording's
            raise DemoError(exc.demo, exc.field, f'{exc.problem} (the times from sample_rate '
                            f'{sample_rate:g} Hz: message i at i / {sample_rate:g} s)') from None
        raise
    start = motion_start_ns(stamps, positions, motion_threshold)
    if start is None:
        raise BagError(
            name, f'the gripper never moves more than motion_threshold = {motion_threshold} m '
            f'from its first pose')
    at = f'(t = {(start - stamps[0]) / 1e9:.3f} s)'
    world = gripper.trimmed()[3][gripper.frame[0]]
    frames = {frame: _object_pose(name, frame, object_topics[frame], rows, start, at, world)
              for frame, rows in objects.items()}
    return RawDemo(trajectory.times, trajectory.states, frames, trajectory.name,
                   trajectory.merged)


def read_demo_bag(path: Union[str, Path], gripper_topic: str, object_topics: Dict[str, str],
                  motion_threshold: float = 0.01, orientation: bool = False,
                  sample_rate: float = 0.0) -> Demo:
    """
    One demo from one bag.

    :func:`read_raw_bag`'s whole recording with its object poses as the frames.
    """
    raw = read_raw_bag(path, gripper_topic, object_topics, motion_threshold, orientation,
                       sample_rate)
    return replace(raw.trajectory, frames=raw.objects)


# -- writing -------------------------------------------------------------------------------------
def _time(t_ns):
    sec, nanosec = ns_to_stamp(t_ns)
    return TYPESTORE.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)


def pose_stamped(t_ns: int, frame_id: str, position: ArrayLike, quaternion: ArrayLike) -> Any:
    """
    Return a rosbags geometry_msgs/PoseStamped stamped ``t_ns``.

    Position in m, quaternion (x, y, z, w).
    """
    T = TYPESTORE.types
    (px, py, pz), (qx, qy, qz, qw) = (float(v) for v in position), (float(v) for v in quaternion)
    return T[POSE_STAMPED](header=T['std_msgs/msg/Header'](stamp=_time(t_ns), frame_id=frame_id),
                           pose=T['geometry_msgs/msg/Pose'](
                               position=T['geometry_msgs/msg/Point'](x=px, y=py, z=pz),
                               orientation=T['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz,
                                                                             w=qw)))


def transform_stamped(t_ns: int, frame_id: str, child_frame_id: str, position: ArrayLike,
                      quaternion: ArrayLike) -> Any:
    """
    Return a rosbags geometry_msgs/TransformStamped stamped ``t_ns``.

    Translation in m, rotation (x, y, z, w).
    """
    T = TYPESTORE.types
    (px, py, pz), (qx, qy, qz, qw) = (float(v) for v in position), (float(v) for v in quaternion)
    return T[TRANSFORM_STAMPED](header=T['std_msgs/msg/Header'](stamp=_time(t_ns),
                                                                frame_id=frame_id),
                                child_frame_id=child_frame_id,
                                transform=T['geometry_msgs/msg/Transform'](
                                    translation=T['geometry_msgs/msg/Vector3'](x=px, y=py, z=pz),
                                    rotation=T['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz,
                                                                               w=qw)))


def write_bag(path: Union[str, Path], messages: Iterable[Tuple[str, str, int, Any]],
              storage: str = 'mcap', qos: Optional[Dict[str, Any]] = None) -> None:
    """
    Write (topic, msgtype, t_ns, rosbags message) tuples to a new bag directory, in time order.

    The bag receive time of each message is ``t_ns``; a message given as bytes is written as
    they are (a damaged one, for tests).  ``qos``: topic -> the
    offered QoS profiles (rosbags ``Qos``) recorded with it; none by default.
    rosbags refuses to overwrite an existing directory.
    """
    if storage not in STORAGES:
        raise ValueError(f'storage must be one of {sorted(STORAGES)}, got {storage!r}')
    messages = sorted(messages, key=lambda m: m[2])
    with Writer(Path(path), version=9, storage_plugin=STORAGES[storage]) as writer:
        conns = {}
        for topic, msgtype, _, _ in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(
                    topic, msgtype, typestore=TYPESTORE,
                    offered_qos_profiles=(qos or {}).get(topic, ()))
        for topic, msgtype, t_ns, msg in messages:
            raw = msg if isinstance(msg, bytes) else bytes(TYPESTORE.serialize_cdr(msg, msgtype))
            writer.write(conns[topic], int(t_ns), raw)


def _ns(t_s):
    return int(round(t_s * 1e9))


def _noisy(pose, position_std, angle_std, rng):
    """
    (position, quaternion) of ``pose`` disturbed by gaussian noise.

    Metres per axis, radians of rotation.
    """
    if not (position_std or angle_std):
        return pose.b, pose.quaternion
    axis_angle = rng.normal(0.0, angle_std, 3)
    angle = np.linalg.norm(axis_angle)
    half = 0.5 * angle
    dq = np.array(
        [*(np.sin(half) * axis_angle / angle if angle > 0 else np.zeros(3)),
         np.cos(half)])
    return pose.b + rng.normal(0.0, position_std, 3), quat_multiply(pose.quaternion, dq)


def demo_bag_messages(demo: Demo, gripper_topic: str = '/gripper/pose',
                      object_topics: Optional[Dict[str, str]] = None, frame_id: str = 'world',
                      gripper_msgtype: str = POSE_STAMPED, object_rate_hz: float = 10.0,
                      pre_roll: float = 0.5, start_ns: int = START_NS,
                      object_noise: Tuple[float, float] = (0.0, 0.0),
                      seed: int = 0) -> List[Tuple[str, str, int, Any]]:
    """
    Return the messages a recording of ``demo`` holds, for :func:`write_bag`.

    The gripper is published at the demo's own sample times from ``start_ns``
    (orientation from 7-D states, else identity); each object's pose at
    ``object_rate_hz`` from ``pre_roll`` seconds before the first gripper
    sample to the last one, with gaussian ``object_noise`` = (position std m,
    rotation std rad) drawn from ``seed``.
    """
    if gripper_msgtype not in GRIPPER_TYPES:
        raise ValueError(
            f'gripper_msgtype must be one of {list(GRIPPER_TYPES)}, got {gripper_msgtype!r}')
    object_topics = object_topics or {f: default_pose_topic(f) for f in demo.frames}
    rng = np.random.default_rng(seed)
    times = demo.times - demo.times[0]
    out = []
    for t, state in zip(times, demo.states):
        t_ns = start_ns + _ns(t)
        q = state[3:] if demo.dim == 7 else (0.0, 0.0, 0.0, 1.0)
        msg = (pose_stamped(t_ns, frame_id, state[:3], q) if gripper_msgtype == POSE_STAMPED
               else transform_stamped(t_ns, frame_id, 'gripper', state[:3], q))
        out.append((gripper_topic, gripper_msgtype, t_ns, msg))
    n_obj = int(np.floor((pre_roll + times[-1]) * object_rate_hz)) + 1
    for frame, topic in object_topics.items():
        for k in range(n_obj):
            t_ns = start_ns - _ns(pre_roll) + _ns(k / object_rate_hz)
            position, quaternion = _noisy(demo.frames[frame], *object_noise, rng)
            out.append(
                (topic, POSE_STAMPED, t_ns, pose_stamped(t_ns, frame_id, position, quaternion)))
    return out


def scene_stream_messages(scenes: Sequence[Dict[str, RigidTransform]], topics: Dict[str, str],
                          frame_id: str = 'world', rate_hz: float = 10.0, hold: float = 1.0,
                          start_ns: int = START_NS) -> List[Tuple[str, str, int, Any]]:
    """
    Return a recorded stream of object poses.

    Each scene (frame -> RigidTransform) held ``hold`` seconds.

    Every tick (``rate_hz``) publishes every frame of the current scene, in
    the order of ``topics`` (frame -> topic), all stamped with the tick time.
    """
    ticks = int(round(hold * rate_hz))
    out = []
    for s, scene in enumerate(scenes):
        for k in range(ticks):
            t_ns = start_ns + _ns((s * ticks + k) / rate_hz)
            for i, (frame, topic) in enumerate(topics.items()):
                pose = scene[frame]
                out.append((topic, POSE_STAMPED, t_ns + i,
                            pose_stamped(t_ns, frame_id, pose.b, pose.quaternion)))
    return out
