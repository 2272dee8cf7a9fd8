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
msg_adapters.

ROS messages <-> numpy, prediction -> Path / PoseArray / MarkerArray, bags <-> demos.
"""

import re
import struct
import subprocess
import sys
import textwrap

from geometry_msgs.msg import Point
from geometry_msgs.msg import Pose
from geometry_msgs.msg import PoseArray
from geometry_msgs.msg import Quaternion
from geometry_msgs.msg import TransformStamped
from geometry_msgs.msg import Vector3
from msg_adapters import bags
from msg_adapters.arrays import checked_transform
from msg_adapters.arrays import ellipsoids
from msg_adapters.arrays import MessageError
from msg_adapters.arrays import ns_to_stamp
from msg_adapters.arrays import path_to_arrays
from msg_adapters.arrays import pose_to_arrays
from msg_adapters.arrays import pose_to_transform
from msg_adapters.arrays import rotation_quaternions
from msg_adapters.arrays import stamp_to_ns
from msg_adapters.bags import BagError
from msg_adapters.bags import demo_bag_messages
from msg_adapters.bags import find_bags
from msg_adapters.bags import mean_quaternion
from msg_adapters.bags import POSE_STAMPED
from msg_adapters.bags import pose_stamped
from msg_adapters.bags import read_demo_bag
from msg_adapters.bags import read_raw_bag
from msg_adapters.bags import robust_pose
from msg_adapters.bags import scene_stream_messages
from msg_adapters.bags import START_NS
from msg_adapters.bags import TRANSFORM_STAMPED
from msg_adapters.bags import transform_stamped
from msg_adapters.bags import TYPESTORE
from msg_adapters.bags import write_bag
from msg_adapters.cdr import ENCAPSULATION
from msg_adapters.cdr import pose_stamped_from_cdr
from msg_adapters.cdr import prediction_cdr
from msg_adapters.ros import CLEAR_RGB
from msg_adapters.ros import MODE_COLOURS
from msg_adapters.ros import mode_ellipsoids
from msg_adapters.ros import obstacle_markers_cdr
from msg_adapters.ros import OBSTACLE_RGBA
from msg_adapters.ros import path_msg
from msg_adapters.ros import pose_msg
from msg_adapters.ros import pose_stamped_msg
from msg_adapters.ros import SHORT_RGB
from msg_adapters.ros import time_msg
from msg_adapters.ros import UNCERTAINTY_ALPHA
from msg_adapters.ros import uncertainty_markers_cdr
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rclpy.serialization import serialize_message
from std_msgs.msg import ColorRGBA
from std_msgs.msg import Header
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.errors import DemoError
from tp_promp_ros.core.errors import FrameError
from tp_promp_ros.core.frames import matrix_to_quat
from tp_promp_ros.core.frames import quat_to_matrix
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.obstacles import Obstacle
from tp_promp_ros.core.preprocess import RawDemo
from tp_promp_ros.datasets.recordings import raw_pick_and_place
from tp_promp_ros.datasets.synthetic import pick_and_place
from tp_promp_ros.testing.launch import child_env
from visualization_msgs.msg import Marker
from visualization_msgs.msg import MarkerArray

TOPICS = {'object_a': '/object_a/pose', 'object_b': '/object_b/pose'}
GRIPPER = '/gripper/pose'


def random_transform(rng, name='frame'):
    q = rng.normal(size=4)
    return RigidTransform.from_pose(rng.uniform(-1, 1, 3), q / np.linalg.norm(q), name=name)


def random_rotation(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.linalg.det(Q))


@pytest.fixture(scope='module')
def demos():
    return pick_and_place(3, seed=11)


# -- poses ---------------------------------------------------------------------------------------
def transform_stamped_msg(transform, frame_id, child_frame_id, t_ns):
    """Return a RigidTransform (pose of child in frame_id) as a geometry_msgs/TransformStamped."""
    (px, py, pz), (qx, qy, qz, qw) = transform.b.tolist(), transform.quaternion.tolist()
    msg = TransformStamped(header=Header(stamp=time_msg(t_ns), frame_id=frame_id),
                           child_frame_id=child_frame_id)
    msg.transform.translation = Vector3(x=px, y=py, z=pz)
    msg.transform.rotation = Quaternion(x=qx, y=qy, z=qz, w=qw)
    return msg


def test_pose_messages_round_trip_rigid_transforms():
    rng = np.random.default_rng(0)
    for _ in range(20):
        T = random_transform(rng)
        for msg in (pose_msg(T.b, T.quaternion), pose_stamped_msg(T.b, T.quaternion, 'world', 5),
                    transform_stamped_msg(T, 'world', 'obj', 5)):
            back = pose_to_transform(msg)
            assert np.allclose(back.A, T.A, atol=1e-12) and np.allclose(back.b, T.b, atol=1e-15)
        position, quaternion = pose_to_arrays(transform_stamped_msg(T, 'world', 'obj', 5))
        assert np.array_equal(position, T.b) and np.allclose(quaternion, T.quaternion)


def test_rosbags_messages_read_like_rclpy_messages():
    T = RigidTransform.from_pose([0.1, -0.2, 0.3], [0.0, 0.0, np.sin(0.4), np.cos(0.4)])
    for rb, rc in ((pose_stamped(7, 'world', T.b,
                                 T.quaternion), pose_stamped_msg(T.b, T.quaternion, 'world', 7)),
                   (transform_stamped(7, 'world', 'g', T.b,
                                      T.quaternion), transform_stamped_msg(T, 'world', 'g', 7))):
        (p1, q1), (p2, q2) = pose_to_arrays(rb), pose_to_arrays(rc)
        assert np.array_equal(p1, p2) and np.array_equal(q1, q2)
        assert stamp_to_ns(rb.header.stamp) == stamp_to_ns(rc.header.stamp) == 7


def test_time_messages_keep_nanoseconds():
    t = 1_700_000_123_456_789_012
    assert stamp_to_ns(time_msg(t)) == t


def test_one_nanosecond_split_serves_scalars_arrays_rclpy_and_rosbags_stamps():
    assert ns_to_stamp(1_700_000_123_456_789_012) == (1_700_000_123, 456_789_012)
    assert ns_to_stamp(-1) == (-1, 999_999_999)   # floor division: nanosec stays in [0, 1e9)
    sec, nanosec = ns_to_stamp(np.array([0, 1_999_999_999, 5]))
    assert sec.tolist() == [0, 1, 0] and nanosec.tolist() == [0, 999_999_999, 5]
    t = 1_700_000_001_000_000_007
    rosbags_stamp = pose_stamped(t, 'world', [0, 0, 0], [0, 0, 0, 1]).header.stamp
    assert (rosbags_stamp.sec, rosbags_stamp.nanosec) == ns_to_stamp(t)
    assert (time_msg(t).sec, time_msg(t).nanosec) == ns_to_stamp(t)


def test_bad_poses_raise_frame_errors_naming_the_frame():
    nan = pose_stamped_msg([np.nan, 0, 0], [0, 0, 0, 1], 'world', 0)
    with pytest.raises(FrameError, match=r'object_a: pose is not finite'):
        pose_to_transform(nan, 'object_a')
    with pytest.raises(FrameError, match=r'object_b orientation: norm 2 is not 1'):
        pose_to_transform(pose_stamped_msg([0, 0, 0], [0, 0, 0, 2], 'world', 0), 'object_b')
    with pytest.raises(MessageError, match='is not a Pose'):
        pose_to_arrays(Path())


@pytest.mark.parametrize(
    'frame_id', ['', 'w', 'map', 'odom', 'world', 'base_l', 'camera1', 'odom_fix', 'r\u00fcck'])
def test_serialized_pose_stamped_reads_exactly_in_either_byte_order(frame_id):
    """Every frame_id length mod 8 (where the pose starts), negative stamps, both encodings."""
    rng = np.random.default_rng(len(frame_id))
    position, quaternion = rng.normal(size=3), rng.normal(size=4)
    t_ns = int(rng.integers(-10**12, 10**18))
    rclpy_raw = serialize_message(pose_stamped_msg(position, quaternion, frame_id, 0))
    sources = [TYPESTORE.serialize_cdr(pose_stamped(t_ns, frame_id, position, quaternion),
                                       POSE_STAMPED, little_endian=little)
               for little in (True, False)]
    assert bytes(sources[1][:2]) == b'\x00\x00'  # big endian really tested
    for raw, stamp in ((rclpy_raw, 0), (bytes(sources[0]), t_ns), (bytes(sources[1]), t_ns)):
        got_stamp, got_frame, got_position, got_quaternion = pose_stamped_from_cdr(raw)
        assert (got_stamp, got_frame) == (stamp, frame_id)
        assert np.array_equal(got_position, position)
        assert np.array_equal(got_quaternion, quaternion)


@pytest.mark.parametrize('frame_id, child', [('w', 'g'), ('world', 'gripper'), ('map', ''),
                                             ('a' * 8, 'b' * 5)])
def test_serialized_transform_stamped_reads_its_translation_and_rotation(frame_id, child):
    """Every frame_id / child_frame_id length mod 8 that moves where the Transform starts."""
    rng = np.random.default_rng(len(frame_id) + 10 * len(child))
    position, quaternion = rng.normal(size=3), rng.normal(size=4)
    t_ns = int(rng.integers(0, 10**18))
    for little in (True, False):
        raw = bytes(TYPESTORE.serialize_cdr(transform_stamped(
            t_ns, frame_id, child, position, quaternion), TRANSFORM_STAMPED,
            little_endian=little))
        got = pose_stamped_from_cdr(raw, 'gripper', transform=True)
        assert got[:2] == (t_ns, frame_id)
        assert np.array_equal(got[2], position) and np.array_equal(got[3], quaternion)
        with pytest.raises(MessageError, match=r'gripper: serialized TransformStamped truncated'):
            pose_stamped_from_cdr(raw[:-1], 'gripper', transform=True)


def test_unreadable_serialized_poses_say_why():
    raw = serialize_message(pose_stamped_msg([1, 2, 3], [0, 0, 0, 1], 'world', 5))
    with pytest.raises(MessageError, match=r'object_a: serialized PoseStamped truncated '
                                           r'\(83 bytes, frame_id length 6\)'):
        pose_stamped_from_cdr(raw[:-1], 'object_a')
    with pytest.raises(MessageError, match=r'truncated \(12 bytes\)'):
        pose_stamped_from_cdr(ENCAPSULATION + bytes(8))
    with pytest.raises(MessageError, match=r'not a plain CDR PoseStamped \(encapsulation '
                                           r'00070000, expected 00010000 or 00000000\)'):
        pose_stamped_from_cdr(b'\x00\x07\x00\x00' + raw[4:])
    bad_name = (ENCAPSULATION + struct.pack('<iII', 0, 0, 3) + b'\xff\xfe\x00' + bytes(1)
                + struct.pack('<7d', 0, 0, 0, 0, 0, 0, 1))
    with pytest.raises(MessageError, match='frame_id is not UTF-8'):
        pose_stamped_from_cdr(bad_name)


def test_pose_transforms_are_the_cores():
    rng = np.random.default_rng(3)
    for _ in range(500):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        b = rng.uniform(-1, 1, 3)
        T, core = checked_transform(b, q, 'o'), RigidTransform.from_pose(b, q)
        assert np.array_equal(T.b, core.b) and np.array_equal(T.A, core.A)
    with pytest.raises(FrameError, match=r'object_b orientation: norm 2 is not 1'):
        checked_transform(np.zeros(3), np.array([0.0, 0, 0, 2]), 'object_b')


# -- predictions ---------------------------------------------------------------------------------
def test_path_stamps_each_pose_at_start_plus_phase_times_duration():
    rng = np.random.default_rng(1)
    mean = rng.normal(size=(7, 3))
    phases = np.linspace(0, 1, 7)
    start = START_NS + 123
    path = path_msg(mean, phases, 2.5, start, 'map', (0.0, 0.0, np.sin(0.1), np.cos(0.1)))
    stamps, positions, quats = path_to_arrays(path)
    assert path.header.frame_id == 'map' and stamp_to_ns(path.header.stamp) == start
    assert [ps.header.frame_id for ps in path.poses] == ['map'] * 7
    assert stamps.tolist() == (start + np.rint(phases * 2.5e9).astype(np.int64)).tolist()
    assert stamps[-1] - stamps[0] == 2_500_000_000
    assert np.array_equal(positions, mean)
    assert np.allclose(quats, [0.0, 0.0, np.sin(0.1), np.cos(0.1)])
    arr = deserialize_message(prediction_cdr(mean, phases, 2.5, start, 'map')[1], PoseArray)
    assert len(arr.poses) == 7 and arr.header.frame_id == 'map' and stamp_to_ns(
        arr.header.stamp) == start
    assert np.array_equal([[p.position.x, p.position.y, p.position.z] for p in arr.poses], mean)
    assert [p.orientation.w for p in arr.poses] == [1.0] * 7


def test_path_takes_orientation_from_a_7d_prediction_normalised():
    mean = np.zeros((3, 7))
    mean[:, 3:] = [[0, 0, 0, 2.0], [0, 0, 1.0, 1.0], [1.0, 0, 0, 0]]
    _, _, quats = path_to_arrays(
        path_msg(mean, [0, 0.5, 1], 1.0, 0, 'w', fixed_orientation=(0, 1, 0, 0)))
    assert np.allclose(quats, [[0, 0, 0, 1], [0, 0, np.sqrt(0.5), np.sqrt(0.5)], [1, 0, 0, 0]])


@pytest.mark.parametrize(
    'frame_id', ['', 'w', 'map', 'odom', 'world', 'base_l', 'camera1', 'odom_fix', 'map_frame'])
@pytest.mark.parametrize('n', [0, 1, 2, 5])
def test_serialized_path_and_pose_array_decode_exactly(frame_id, n):
    """
    Check every CDR alignment case (frame_id length mod 8, first element on or off 8).

    Two independent decoders.
    """
    rng = np.random.default_rng(n)
    positions, raw_quats = rng.normal(size=(n, 3)), rng.normal(size=(n, 4))
    quats = raw_quats / np.linalg.norm(raw_quats, axis=1, keepdims=True)  # as sent: normalised
    phases = np.sort(rng.uniform(0.0, 1.0, size=n))
    stamps = START_NS + 5 + np.rint(phases * 7.5e9).astype(np.int64)
    raw_path, raw_poses = prediction_cdr(np.hstack([positions, raw_quats]), phases, 7.5,
                                         START_NS + 5, frame_id)
    for path in (deserialize_message(raw_path, Path),
                 TYPESTORE.deserialize_cdr(raw_path, 'nav_msgs/msg/Path')):
        got_stamps, got_positions, got_quats = path_to_arrays(path)
        assert path.header.frame_id == frame_id and stamp_to_ns(path.header.stamp) == START_NS + 5
        assert [p.header.frame_id for p in path.poses] == [frame_id] * n
        assert got_stamps.tolist() == stamps.tolist()
        assert np.array_equal(got_positions, positions) and np.array_equal(got_quats, quats)
    for arr in (deserialize_message(raw_poses, PoseArray),
                TYPESTORE.deserialize_cdr(raw_poses, 'geometry_msgs/msg/PoseArray')):
        assert arr.header.frame_id == frame_id and stamp_to_ns(arr.header.stamp) == START_NS + 5
        assert len(arr.poses) == n
        assert np.array_equal(
            np.reshape([[p.position.x, p.position.y, p.position.z] for p in arr.poses], (-1, 3)),
            positions)
        assert np.array_equal(
            np.reshape([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                        for p in arr.poses], (-1, 4)), quats)


@pytest.mark.parametrize('frame_id', ['', 'w', 'abc', 'world', 'camera1', 'odom_fix', 'r\u00fcck'])
def test_serialized_path_is_the_canonical_bytes_on_every_call(frame_id):
    """
    Check the padding between fields is zero, not what freed memory held.

    The reference is rosbags' serialization: zero padding (rclpy's leaves it unwritten).
    """
    rng = np.random.default_rng(len(frame_id))
    mean, phases = rng.normal(size=(4, 7)), np.linspace(0.0, 1.0, 4)
    sent = set()
    for _ in range(5):
        # numpy hands out again the last 7 blocks freed of each size below 1 KiB: all 0xff here
        freed = [np.full(size, 0xff, np.uint8) for size in range(4, 1024, 4) for _ in range(7)]
        del freed
        sent.add(prediction_cdr(mean, phases, 2.0, START_NS, frame_id))
    assert len(sent) == 1
    for raw, msgtype in zip(sent.pop(), ('nav_msgs/msg/Path', 'geometry_msgs/msg/PoseArray')):
        canonical = TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(raw, msgtype), msgtype)
        assert raw == bytes(canonical)


def test_fixed_orientation_must_be_a_unit_quaternion():
    with pytest.raises(MessageError, match=r'fixed orientation: expected a unit quaternion'):
        path_msg(np.zeros((2, 3)), [0, 1], 1.0, 0, 'w', fixed_orientation=(0, 0, 0, 0.5))


def test_ellipsoids_have_two_sigma_axes_along_the_eigenvectors():
    rng = np.random.default_rng(2)
    stds = np.array([[0.01, 0.02, 0.05], [0.003, 0.003, 0.03], [0.04, 0.01, 0.02]])
    rots = [random_rotation(rng) for _ in stds]
    covs = np.stack([R @ np.diag(s ** 2) @ R.T for R, s in zip(rots, stds)])
    diameters, quats = ellipsoids(covs)
    for cov, d, q, s in zip(covs, diameters, quats, stds):
        assert np.allclose(np.sort(d), np.sort(4.0 * s))            # full axis = 2 x 2 sigma
        R = quat_to_matrix(q)
        assert np.isclose(np.linalg.det(R), 1.0)                     # proper rotation
        assert np.allclose(R @ np.diag((d / 4.0) ** 2) @ R.T, cov, atol=1e-12)


def test_ellipsoids_reject_bad_covariances():
    with pytest.raises(MessageError, match='negative eigenvalue'):
        ellipsoids(np.diag([1e-4, 1e-4, -1e-4])[None])
    with pytest.raises(MessageError, match=r'finite \(N, 3, 3\)'):
        ellipsoids(np.full((1, 3, 3), np.nan))


def test_uncertainty_markers_one_colour_per_mode_and_a_deleteall_first():
    rng = np.random.default_rng(3)
    modes = []
    for _ in range(2):
        R = random_rotation(rng)
        cov = np.zeros((20, 7, 7))
        cov[:] = np.eye(7) * 1e-6
        cov[:, :3, :3] = R @ np.diag([1e-4, 4e-4, 9e-4]) @ R.T
        modes.append((rng.normal(size=(20, 7)), cov))
    msg = deserialize_message(
        uncertainty_markers_cdr(mode_ellipsoids(modes, 5), START_NS, 'world'), MarkerArray)
    first, rest = msg.markers[0], msg.markers[1:]
    assert first.action == Marker.DELETEALL
    assert len(rest) == 10 and [m.id for m in rest] == list(range(10))
    assert {m.type
            for m in rest} == {Marker.SPHERE} and {m.header.frame_id
                                                   for m in rest} == {'world'}
    for mode, markers in enumerate((rest[:5], rest[5:])):
        mean, cov = modes[mode]
        float32_rgb = tuple(np.float32(MODE_COLOURS[mode]).tolist())  # ColorRGBA is float32
        assert {(m.color.r, m.color.g, m.color.b) for m in markers} == {float32_rgb}
        picks = [0, 5, 10, 14, 19]
        assert np.allclose([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                            for m in markers], mean[picks, :3])
        m = markers[2]
        R = quat_to_matrix([
            m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w
        ])
        d = np.array([m.scale.x, m.scale.y, m.scale.z])
        assert np.allclose(R @ np.diag((d / 4) ** 2) @ R.T, cov[10, :3, :3], atol=1e-12)


def test_batch_rotation_quaternions_agree_with_the_core_on_every_shepperd_branch():
    rng = np.random.default_rng(5)
    turns = [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]
    rotations = np.array([random_rotation(rng) for _ in range(400)] + turns)
    got = rotation_quaternions(rotations)
    assert np.abs(got - [matrix_to_quat(R) for R in rotations]).max() < 1e-15
    assert np.all(got[:, 3] >= 0) and rotation_quaternions(np.zeros((0, 3, 3))).shape == (0, 4)


def expected_marker(header, ns, mid, mtype, action, pose=None, scale=(0, 0, 0), rgba=(0, 0, 0, 0),
                    points=()):
    """Build a Marker field by field as rclpy objects: what the serialized one must decode to."""
    m = Marker(header=header, ns=ns, id=mid, type=mtype, action=action)
    if pose is not None:
        m.pose = Pose(position=Point(x=pose[0], y=pose[1], z=pose[2]),
                      orientation=Quaternion(x=pose[3], y=pose[4], z=pose[5], w=pose[6]))
    m.scale = Vector3(x=float(scale[0]), y=float(scale[1]), z=float(scale[2]))
    r, g, b, a = np.float32(rgba).tolist()  # as the wire carries them
    m.color = ColorRGBA(r=r, g=g, b=b, a=a)
    m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in points]
    return m


def decoded_marker_arrays(raw):
    """Decode a serialized MarkerArray by rclpy, and by rosbags (fields compared to rclpy's)."""
    msg = deserialize_message(raw, MarkerArray)
    other = TYPESTORE.deserialize_cdr(raw, 'visualization_msgs/msg/MarkerArray')
    assert len(other.markers) == len(msg.markers)
    for a, b in zip(msg.markers, other.markers):
        assert (a.ns, a.id, a.type, a.action, a.header.frame_id, a.text, a.mesh_resource) == (
            b.ns, b.id, b.type, b.action, b.header.frame_id, b.text, b.mesh_resource)
        assert [a.pose.position.x, a.scale.x, a.color.r, len(a.points)] == [
            b.pose.position.x, b.scale.x, b.color.r, len(b.points)]
    return msg


@pytest.mark.parametrize('frame_id', ['w', 'map', 'world', 'base_link', 'camera_1'])
def test_serialized_uncertainty_markers_decode_to_the_markers_built_field_by_field(frame_id):
    """Every frame_id length mod 8 and 1 - 3 modes: where each marker's pose lands varies."""
    rng = np.random.default_rng(len(frame_id))
    for n_modes, n in ((2, 6), (1, 3), (3, 4)):
        modes = []
        for _ in range(n_modes):
            A = rng.normal(size=(12, 3, 3))
            modes.append((rng.normal(size=(12, 3)), A @ np.swapaxes(A, 1, 2) * 1e-4))
        per_mode = mode_ellipsoids(modes, n)
        header = Header(stamp=time_msg(START_NS + n), frame_id=frame_id)
        expected = [expected_marker(header, 'uncertainty', 0, Marker.ARROW, Marker.DELETEALL)]
        for mode, (centres, diameters, rotations) in enumerate(per_mode):
            for p, d, q in zip(centres, diameters, rotation_quaternions(rotations)):
                expected.append(expected_marker(
                    header, 'uncertainty', len(expected) - 1, Marker.SPHERE, Marker.ADD,
                    [*p, *q], d, [*MODE_COLOURS[mode], UNCERTAINTY_ALPHA]))
        got = decoded_marker_arrays(uncertainty_markers_cdr(per_mode, START_NS + n, frame_id))
        assert len(got.markers) == n_modes * n + 1 and got.markers == expected


def test_serialized_obstacle_markers_decode_to_spheres_and_clearance_lines():
    obstacles = [Obstacle(np.array([0.5, 0.0, 0.2]), 0.05, name='a'),
                 Obstacle(np.array([0.1, 0.3, 0.2]), 0.1, name='b')]
    nearest = np.array([[0.5, 0.2, 0.2], [0.1, 0.3, 0.5]])
    clearances = np.array([0.15, 0.005])
    raw = obstacle_markers_cdr(obstacles, nearest, clearances, 0.02, START_NS, 'world')
    header = Header(stamp=time_msg(START_NS), frame_id='world')
    expected = [expected_marker(header, 'obstacles', 0, Marker.ARROW, Marker.DELETEALL)]
    for k, (o, p, rgb) in enumerate(zip(obstacles, nearest, (CLEAR_RGB, SHORT_RGB))):
        surface = o.centre + o.radius * (p - o.centre) / np.linalg.norm(p - o.centre)
        expected += [
            expected_marker(header, 'obstacles', 2 * k, Marker.SPHERE, Marker.ADD,
                            [*o.centre, 0, 0, 0, 1], [2 * o.radius] * 3, OBSTACLE_RGBA),
            expected_marker(header, 'obstacles', 2 * k + 1, Marker.LINE_LIST, Marker.ADD,
                            scale=[0.005, 0, 0], rgba=[*rgb, 1.0], points=[surface, p])]
    assert decoded_marker_arrays(raw).markers == expected
    cleared = decoded_marker_arrays(
        obstacle_markers_cdr([], np.zeros((0, 3)), np.zeros(0), 0.02, START_NS, 'world'))
    assert cleared.markers == expected[:1]
    with pytest.raises(MessageError, match='obstacle clearances: not finite'):
        obstacle_markers_cdr(obstacles, nearest, [np.nan, 0.1], 0.02, START_NS, 'world')


# -- bags ----------------------------------------------------------------------------------------
@pytest.mark.parametrize('storage, gripper_type', [('mcap', POSE_STAMPED),
                                                   ('sqlite3', TRANSFORM_STAMPED)])
def test_demo_bag_round_trip(tmp_path, demos, storage, gripper_type):
    demo = demos[0]
    write_bag(tmp_path / 'bag',
              demo_bag_messages(demo, GRIPPER, TOPICS, gripper_msgtype=gripper_type), storage)
    back = read_demo_bag(tmp_path / 'bag', GRIPPER, TOPICS)
    assert back.name == 'bag' and list(back.frames) == ['object_a', 'object_b']
    assert np.abs(back.times - demo.times).max() < 1e-9
    assert np.array_equal(back.states, demo.states)
    for f in TOPICS:
        assert np.allclose(back.frames[f].A, demo.frames[f].A, atol=1e-12)
        assert np.array_equal(back.frames[f].b, demo.frames[f].b)


def test_message_counts_are_bounded_and_a_short_metadata_count_still_reads_all(
        tmp_path, demos, monkeypatch):
    demo = demos[0]
    write_bag(tmp_path / 'bag', demo_bag_messages(demo, GRIPPER, TOPICS))
    n_objects = 2 * (int(np.floor((0.5 + demo.times[-1] - demo.times[0]) * 10)) + 1)
    total = len(demo.times) + n_objects
    # the metadata's counts size the arrays; counts understated (1 each) grow them instead
    meta = tmp_path / 'bag' / 'metadata.yaml'
    meta.write_text(re.sub(r'(\n  - message_count: )\d+', r'\g<1>1', meta.read_text()))
    back = read_demo_bag(tmp_path / 'bag', GRIPPER, TOPICS)
    assert np.array_equal(back.states, demo.states)
    assert np.abs(back.times - (demo.times - demo.times[0])).max() < 1e-9
    monkeypatch.setattr(bags, 'MAX_MESSAGES', total - 1)
    with pytest.raises(BagError, match=f"bag 'bag': more than {total - 1} messages on the "
                                       f'gripper and object topics, more than the {total - 1}'):
        read_demo_bag(tmp_path / 'bag', GRIPPER, TOPICS)
    write_bag(tmp_path / 'counted', demo_bag_messages(demo, GRIPPER, TOPICS))
    with pytest.raises(BagError, match=f"bag 'counted': {total} messages on the gripper and "
                                       'object topics by its metadata, more than'):
        read_demo_bag(tmp_path / 'counted', GRIPPER, TOPICS)


def test_object_pose_is_a_robust_average_of_the_messages_before_the_motion(tmp_path, demos):
    demo = demos[1]
    msgs = demo_bag_messages(demo, GRIPPER, TOPICS, object_noise=(0.001, np.deg2rad(0.5)), seed=4)
    # One wild outlier before the motion, and object_a carried away after it starts.
    t_outlier = START_NS - 200_000_000
    msgs.append(('/object_a/pose', POSE_STAMPED, t_outlier,
                 pose_stamped(t_outlier, 'world', [5, 5, 5], [1, 0, 0, 0])))
    for k in range(10):
        t = START_NS + 2_000_000_000 + k
        msgs.append(
            ('/object_a/pose', POSE_STAMPED, t, pose_stamped(t, 'world', [0, 0, 1], [0, 0, 0, 1])))
    write_bag(tmp_path / 'noisy', msgs)
    back = read_demo_bag(tmp_path / 'noisy', GRIPPER, TOPICS)
    for f in TOPICS:
        true = demo.frames[f]
        assert np.linalg.norm(back.frames[f].b - true.b) < 0.002
        angle = np.arccos(np.clip((np.trace(true.A.T @ back.frames[f].A) - 1) / 2, -1, 1))
        assert angle < np.deg2rad(1.0)


def test_raw_bag_is_the_whole_recording_with_object_poses_from_before_the_motion(tmp_path):
    rec = raw_pick_and_place(1, seed=8)[0]                  # rests around the motion, 1 mm noise
    raw, onset = rec.raw, rec.truth.onset
    recorded = Demo(raw.times, raw.states, raw.objects, 'session')
    msgs = demo_bag_messages(recorded, GRIPPER, TOPICS, object_noise=(0.001, np.deg2rad(0.5)),
                             seed=5)
    for k in range(100):  # object_a carried away once the motion is under way
        t = START_NS + int(raw.times[onset + 15] * 1e9) + k
        msgs.append(
            ('/object_a/pose', POSE_STAMPED, t, pose_stamped(t, 'world', [0, 0, 1], [0, 0, 0, 1])))
    write_bag(tmp_path / 'session', msgs, 'sqlite3')
    back = read_raw_bag(tmp_path / 'session', GRIPPER, TOPICS)
    assert isinstance(back, RawDemo) and back.name == 'session' and list(
        back.objects) == list(TOPICS)
    assert np.abs(back.times - raw.times).max() < 1e-9 and np.array_equal(
        back.states, raw.states)  # not cropped
    for f, true in rec.truth.frames.items():
        assert np.linalg.norm(back.objects[f].b - true.b) < 0.002
        assert np.arccos(np.clip((np.trace(true.A.T @ back.objects[f].A) - 1) / 2, -1,
                                 1)) < np.deg2rad(1.0)
    with_orientation = read_raw_bag(tmp_path / 'session', GRIPPER, TOPICS, orientation=True)
    assert with_orientation.states.shape == (len(raw.times), 7)
    assert np.array_equal(with_orientation.states[:, 3:],
                          np.tile([0.0, 0.0, 0.0, 1.0], (len(raw.times), 1)))
    demo = read_demo_bag(tmp_path / 'session', GRIPPER, TOPICS)   # the same recording as a demo
    assert np.array_equal(demo.states, back.states) and demo.frames == back.objects


def test_robust_pose_ignores_quaternion_sign_and_outliers():
    q = np.array([0.0, 0.0, np.sin(0.3), np.cos(0.3)])
    quats = np.array([q, -q, q, -q, [1.0, 0, 0, 0]])
    positions = np.array([[1, 2, 3]] * 4 + [[100, 100, 100]], dtype=float)
    p, qm = robust_pose(positions, quats)
    assert np.array_equal(p, [1, 2, 3]) and np.allclose(qm, q)
    assert np.allclose(mean_quaternion([q, -q]), q)


def test_orientation_states_are_7d_and_sign_continuous(tmp_path):
    t = np.linspace(0, 2, 30)
    angle = np.linspace(0, 1.0, 30)
    quats = np.column_stack([np.zeros(30), np.zeros(30), np.sin(angle / 2), np.cos(angle / 2)])
    quats[::2] *= -1                                          # same rotations, alternating sign
    states = np.hstack([np.column_stack([t * 0.1, np.zeros(30), np.zeros(30)]), quats])
    demo = Demo(t, states, {'object_a': RigidTransform()}, 'rot')
    write_bag(tmp_path / 'rot', demo_bag_messages(demo, GRIPPER, {'object_a': '/object_a/pose'}))
    back = read_demo_bag(tmp_path / 'rot', GRIPPER, {'object_a': '/object_a/pose'},
                         orientation=True)
    assert back.states.shape == (30, 7)
    assert np.all(np.einsum('ij,ij->i', back.states[1:, 3:], back.states[:-1, 3:]) > 0)
    assert np.allclose(np.abs(back.states[:, 3:]), np.abs(quats))
    assert read_demo_bag(tmp_path / 'rot', GRIPPER, {
        'object_a': '/object_a/pose'
    }).states.shape == (30, 3)


def _write(tmp_path, name, messages, storage='mcap'):
    write_bag(tmp_path / name, messages, storage)
    return tmp_path / name


def test_bag_problems_name_the_bag_and_the_reason(tmp_path, demos):
    demo = demos[2]
    good = demo_bag_messages(demo, GRIPPER, TOPICS)

    cases = {
        'no_object_b': ([m for m in good if m[0] != '/object_b/pose'], BagError,
                        r"bag 'no_object_b': missing topic\(s\) \['/object_b/pose'\]"),
        'nan_gripper': (
            [
                m if not (m[0] == GRIPPER and m[2] == START_NS + 100_000_000) else
                (m[0], m[1], m[2], pose_stamped(m[2], 'world', [np.nan, 0, 0], [0, 0, 0, 1]))
                for m in good
            ], BagError,
            r"bag 'nan_gripper': gripper pose on '/gripper/pose' is not finite at sample 3"),
        'nan_object': ([
            m if not (m[0] == '/object_a/pose' and m[2] == START_NS) else
            (m[0], m[1], m[2], pose_stamped(m[2], 'world', [0, 0, 0], [0, 0, 0, np.nan]))
            for m in good
        ], BagError, r"bag 'nan_object': object_a pose on '/object_a/pose' is not finite"),
        'short': ([m for m in good if m[0] != GRIPPER or m[2] < START_NS + 100_000_000], DemoError,
                  r"demo 'short', field 'times': 3 samples, need at least 5"),
        'late_objects': (
            [m for m in good if m[0] == GRIPPER or m[2] > START_NS + 2_000_000_000], BagError,
            r"bag 'late_objects': no object_a pose on '/object_a/pose' before the motion"),
        'other_frame': (
            [
                m if m[0] != '/object_b/pose' else
                (m[0], m[1], m[2],
                 pose_stamped(m[2], 'camera', demo.frames['object_b'].b, [0, 0, 0, 1]))
                for m in good
            ], BagError,
            r"bag 'other_frame': object_b poses .* in frame\(s\) \['camera'\], the gripper in "
            r"'world'"),
        'still': ([
            m if m[0] != GRIPPER else
            (m[0], m[1], m[2], pose_stamped(m[2], 'world', [0, 0, 0], [0, 0, 0, 1])) for m in good
        ], BagError, r"bag 'still': the gripper never moves more than motion_threshold"),
        'wrong_type': (
            [m for m in good if m[0] != '/object_a/pose'] +
            [('/object_a/pose', 'std_msgs/msg/String', START_NS,
              TYPESTORE.types['std_msgs/msg/String'](data='x'))], BagError,
            r"bag 'wrong_type': object_a topic '/object_a/pose' has type std_msgs/msg/String"),
        'gripper_reframed': (
            [m if m[0] != GRIPPER or m[2] < START_NS + 1_000_000_000 else
             (m[0], m[1], m[2], pose_stamped(m[2], 'camera', [0, 0, 0], [0, 0, 0, 1]))
             for m in good], BagError,
            r"^bag 'gripper_reframed': gripper pose on '/gripper/pose' is in frame 'camera' at "
            r"sample 30 \(t = 1\.000 s\), the samples before it in 'world'$"),
        # what trackers send while the object is occluded, in every message before the motion
        'lost_object': (
            [m if m[0] != '/object_b/pose' else
             (m[0], m[1], m[2], pose_stamped(m[2], 'world', [0, 0, 0], [0, 0, 0, 0]))
             for m in good], BagError,
            r"^bag 'lost_object': object_b pose on '/object_b/pose': every quaternion before the "
            r'motion starts \(t = \d\.\d{3} s\) has norm 0, expected a unit quaternion '
            r'\(x, y, z, w\)$'),
    }
    for name, (messages, error, pattern) in cases.items():
        with pytest.raises(error, match=pattern):
            read_demo_bag(_write(tmp_path, name, messages), GRIPPER, TOPICS)
    # occluded in one message: that message is left out of the pose, as if never sent
    lost = ('/object_a/pose', POSE_STAMPED, START_NS - 300_000_000)
    once = read_demo_bag(_write(tmp_path, 'once_lost_object', [
        m if m[:3] != lost else (*lost, pose_stamped(m[2], 'world', [0, 0, 0], [0, 0, 0, 0]))
        for m in good]), GRIPPER, TOPICS)
    never = read_demo_bag(_write(tmp_path, 'never_sent', [m for m in good if m[:3] != lost]),
                          GRIPPER, TOPICS)
    assert np.array_equal(once.frames['object_a'].b, never.frames['object_a'].b)
    assert np.array_equal(once.frames['object_a'].A, never.frames['object_a'].A)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_damaged_bags_are_reported_as_unreadable(tmp_path, demos, storage):
    bag = _write(tmp_path, f'damaged_{storage}', demo_bag_messages(demos[0], GRIPPER, TOPICS),
                 storage)
    data = next(p for p in bag.iterdir() if p.name != 'metadata.yaml')
    data.write_bytes(data.read_bytes()[:200] + b'\0garbage' * 50)
    with pytest.raises(BagError, match=rf"bag 'damaged_{storage}': unreadable bag \("):
        read_demo_bag(bag, GRIPPER, TOPICS)
    (tmp_path / 'empty_dir').mkdir()
    with pytest.raises(BagError, match=r"bag 'empty_dir': not a bag: .*metadata"):
        read_demo_bag(tmp_path / 'empty_dir', GRIPPER, TOPICS)


def test_unreadable_messages_are_named_by_topic_and_index(tmp_path, demos):
    """The gripper's TransformStamped too: the raw CDR reader reads either type."""
    good = demo_bag_messages(demos[0], GRIPPER, TOPICS, gripper_msgtype=TRANSFORM_STAMPED)
    cases = [
        ('/object_a/pose', 3, lambda raw: raw[:-10],
         'serialized PoseStamped truncated (74 bytes, frame_id length 6)'),
        (GRIPPER, 40, lambda raw: raw[:30],
         'serialized TransformStamped truncated (30 bytes, frame_id length 6)'),
        (GRIPPER, 5, lambda raw: raw[:16] + b'\xff' + raw[17:],   # the first byte of 'world'
         "frame_id is not UTF-8 ('utf-8' codec can't decode byte 0xff in position 0: "
         'invalid start byte)'),
        ('/object_b/pose', 2, lambda raw: b'\x00\x07\x00\x00' + raw[4:],   # XCDR2
         'not a plain CDR PoseStamped (encapsulation 00070000, expected 00010000 or 00000000)'),
    ]
    for n, (topic, k, damage, problem) in enumerate(cases):
        messages = list(good)
        i = [j for j, m in enumerate(good) if m[0] == topic][k]
        _, msgtype, t_ns, msg = good[i]
        messages[i] = (topic, msgtype, t_ns, damage(bytes(TYPESTORE.serialize_cdr(msg, msgtype))))
        with pytest.raises(BagError) as err:
            read_demo_bag(_write(tmp_path, f'bag_{n}', messages), GRIPPER, TOPICS)
        assert str(err.value) == f"bag 'bag_{n}': {topic!r} message {k}: {problem}"


def test_find_bags_takes_one_bag_or_every_subdirectory(tmp_path, demos):
    for d in demos:
        _write(tmp_path / 'set', d.name, demo_bag_messages(d, GRIPPER, TOPICS))
    (tmp_path / 'set' / '.hidden').mkdir()
    (tmp_path / 'set' / 'notes.txt').write_text('x')
    assert [p.name for p in find_bags(tmp_path / 'set')] == ['demo_0', 'demo_1', 'demo_2']
    assert find_bags(tmp_path / 'set' / 'demo_1') == [tmp_path / 'set' / 'demo_1']
    # as a person numbers them (what `ros2 bag record -o demo_N` leaves): 2 before 10
    for name in ('demo_10', 'demo_01', 'demo_2b', 'Demo_3', 'demo'):
        (tmp_path / 'set' / name).mkdir()
    assert [p.name for p in find_bags(tmp_path / 'set')] == [
        'Demo_3', 'demo', 'demo_0', 'demo_01', 'demo_1', 'demo_2', 'demo_2b', 'demo_10']
    with pytest.raises(BagError, match='not a directory'):
        find_bags(tmp_path / 'missing')


def test_a_recording_without_metadata_is_a_bag_that_says_to_reindex_it(tmp_path, demos):
    """What a killed ``ros2 bag record`` leaves: its data file, no metadata.yaml."""
    bags_dir = tmp_path / 'set'
    for demo, storage in zip(demos, ('mcap', 'sqlite3')):
        bag = _write(bags_dir, demo.name, demo_bag_messages(demo, GRIPPER, TOPICS), storage)
        (bag / 'metadata.yaml').unlink()
    killed = bags_dir / 'demo_0'
    assert find_bags(killed) == [killed]
    for bag, data in ((killed, 'demo_0.mcap'), (bags_dir / 'demo_1', 'demo_1.db3')):
        with pytest.raises(BagError) as err:
            read_demo_bag(bag, GRIPPER, TOPICS)
        assert str(err.value) == (f"bag '{bag.name}': holds a recording ({data}) but no "
                                  'metadata.yaml (run `ros2 bag reindex` on it)')
    # a recording beside the bags: that folder is listed too, as a bag to report
    (bags_dir / 'loose.mcap').write_bytes((killed / 'demo_0.mcap').read_bytes())
    assert find_bags(bags_dir) == [bags_dir, killed, bags_dir / 'demo_1']


def test_scene_stream_publishes_every_frame_each_tick_in_topic_order():
    a, b = RigidTransform(b=[1, 0, 0]), RigidTransform(b=[0, 1, 0])
    msgs = scene_stream_messages([{
        'object_a': a,
        'object_b': b
    }, {
        'object_a': b,
        'object_b': b
    }], TOPICS, rate_hz=10.0, hold=0.3)
    assert [m[0] for m in msgs] == ['/object_a/pose', '/object_b/pose'] * 6
    stamps = [stamp_to_ns(m[3].header.stamp) for m in msgs]
    assert stamps[::2] == [START_NS + k * 100_000_000
                           for k in range(6)] and stamps[::2] == stamps[1::2]
    assert [m[3].pose.position.x for m in msgs[::2]] == [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]


def test_bag_reading_and_training_work_without_rclpy(tmp_path, demos):
    """The learner's bag path in a process where importing rclpy or a ROS message package fails."""
    for d in demos:
        _write(tmp_path / 'bags', d.name, demo_bag_messages(d, GRIPPER, TOPICS))
    code = textwrap.dedent(f"""
        import sys
        BLOCKED = ('rclpy', 'geometry_msgs', 'nav_msgs', 'std_msgs', 'visualization_msgs',
                   'builtin_interfaces')
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split('.')[0] in BLOCKED:
                    raise ImportError('blocked: ' + name)
        sys.meta_path.insert(0, Block())
        from msg_adapters.bags import read_raw_bag
        from tp_promp_ros.nodes.training import TrainingConfig, train
        raw = read_raw_bag({str(tmp_path / 'bags' / 'demo_0')!r}, {GRIPPER!r}, {TOPICS!r})
        print('RAW', type(raw).__name__, raw.name, raw.states.shape, sorted(raw.objects))
        for preprocess in (True, False):
            # no outlier removal: with 3 demos a leave-one-out 3-sigma test drops one in ~40 % of
            # random sets
            report = train(TrainingConfig({str(tmp_path / 'bags')!r},
                                          {str(tmp_path / 'model.npz')!r}, n_rbf=6,
                                          preprocess=preprocess, outlier_sigma=0,
                                          min_demos=3, auto=False))
            print('DEMOS', list(report.demos), 'REPORT', report.preprocessing is not None)
        loaded = [m for m in sys.modules if m.split('.')[0] in BLOCKED]
        print('LOADED', loaded)
    """)
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60,
                         env=child_env())
    assert out.returncode == 0, out.stderr
    n = len(demos[0].times)
    assert f"RAW RawDemo demo_0 ({n}, 3) ['object_a', 'object_b']" in out.stdout
    trained = [line for line in out.stdout.splitlines() if line.startswith('DEMOS')]
    assert trained == [
        f"DEMOS ['demo_0', 'demo_1', 'demo_2'] REPORT {preprocessed}"
        for preprocessed in (True, False)
    ]
    assert 'LOADED []' in out.stdout
    assert (tmp_path / 'model.npz').is_file()
