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

"""The predictor's republish rule (inputs.moved) and via-point time rule, without a node."""

from msg_adapters.arrays import MessageError
import numpy as np
import pytest
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.nodes.inputs import as_via_points, timed_points
from tp_promp_ros.nodes.scene import change, moved, ObjectPose

MIN_MOTION, MIN_ROTATION = 0.001, 0.01


def pose(position, angle=0.0, sign=1.0):
    """Return an ObjectPose at ``position`` (m) turned ``angle`` rad about z; ``sign`` flips q."""
    q = sign * np.array([0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2)])
    return ObjectPose.of(RigidTransform.from_pose(position, q), q, 0, 0)


def changed(**poses):
    base = {'a': pose([0.1, 0.2, 0.3]), 'b': pose([0.5, 0.0, 0.0], 0.3)}
    return moved({**base, **poses}, base, MIN_MOTION, MIN_ROTATION)


def test_nothing_published_yet_counts_as_moved():
    assert moved({'a': pose([0, 0, 0])}, None, MIN_MOTION, MIN_ROTATION)


def test_motion_and_rotation_beyond_their_thresholds_republish_and_below_do_not():
    assert not changed()
    assert not changed(a=pose([0.1 + 0.9 * MIN_MOTION, 0.2, 0.3]))
    assert changed(a=pose([0.1, 0.2, 0.3 + 1.1 * MIN_MOTION]))
    assert not changed(b=pose([0.5, 0.0, 0.0], 0.3 + 0.9 * MIN_ROTATION))
    assert changed(b=pose([0.5, 0.0, 0.0], 0.3 - 1.1 * MIN_ROTATION))


def test_a_change_says_which_object_moved_or_turned_how_much_and_over_what():
    base = {'a': pose([0.1, 0.2, 0.3]), 'b': pose([0.5, 0.0, 0.0], 0.3)}
    assert change(base, base, MIN_MOTION, MIN_ROTATION) is None
    turned = {**base, 'b': pose([0.5, 0.0, 0.003], 0.32)}
    assert change(turned, base, MIN_MOTION, MIN_ROTATION) == (
        'b moved 0.0030 m and turned 0.0200 rad, over 0.0010 m or 0.0100 rad')
    assert change(turned, base, 0.01, MIN_ROTATION) == (
        'b moved 0.0030 m and turned 0.0200 rad, over 0.0100 m or 0.0100 rad')
    assert change(turned, base, 0.01, 0.05) is None
    # an object's jitter raises its thresholds to 4 times it where that is larger
    assert change(turned, base, MIN_MOTION, MIN_ROTATION, {'b': (0.0005, 0.004)}) == (
        'b moved 0.0030 m and turned 0.0200 rad, over 0.0020 m or 0.0160 rad')
    assert change(turned, base, MIN_MOTION, MIN_ROTATION, {'b': (0.001, 0.006)}) is None


def test_a_flipped_quaternion_is_the_same_orientation():
    assert not changed(b=pose([0.5, 0.0, 0.0], 0.3, sign=-1.0))


def test_object_poses_keep_the_transform_and_a_unit_quaternion():
    q = np.array([0.0, 0.0, 0.6, 0.8]) * (1 + 1e-7)  # within the core's unit-norm tolerance
    T = RigidTransform.from_pose([1.0, 2.0, 3.0], q)
    p = ObjectPose.of(T, q, 5, 7)
    assert p.transform is T and (p.stamp_ns, p.received_ns) == (5, 7)
    assert p.position == (1.0, 2.0, 3.0)
    assert np.allclose(p.quaternion, [0.0, 0.0, 0.6, 0.8], atol=1e-15)


def via_path(points, frame='world', pose_frame=''):
    """Return a nav_msgs/Path of via-points: (stamp s, position) pairs."""
    from msg_adapters.ros import pose_stamped_msg
    from nav_msgs.msg import Path
    path = Path()
    path.header.frame_id = frame
    path.poses = [pose_stamped_msg(p, (0, 0, 0, 1), pose_frame, int(t * 1e9)) for t, p in points]
    return path


def test_via_point_stamps_before_the_plan_start_are_times_from_start_and_later_ones_absolute():
    start_ns = 100 * 10**9
    notes = []
    points = timed_points(via_path([(0.0, [1, 2, 3]), (1.5, [4, 5, 6]), (101.5, [7, 8, 9])]),
                          'world', start_ns, 3, notes)
    assert [p.t for p in points] == [0.0, 1.5, 1.5] and notes == []
    vias = as_via_points(points, 3.0, 0.02)
    assert [v.phase for v in vias] == [0.0, 0.5, 0.5] and {v.std for v in vias} == {0.02}
    assert np.array_equal(vias[2].position, [7, 8, 9])
    timed_points(via_path([(1.0, [0, 0, 0])], frame=''), 'world', None, 1, notes)
    assert notes == ["via-point 0: empty frame_id, taken as fixed_frame 'world'"]


def test_via_point_errors_name_the_pose_and_the_problem():
    def bad(path, limit=5, duration=3.0):
        with pytest.raises(MessageError) as info:
            as_via_points(timed_points(path, 'world', None, limit, []), duration, 0.01)
        return str(info.value)

    assert bad(via_path([(0.0, [0, 0, 0]), (1.0, [0, 0, 0])], pose_frame='camera')) == (
        "via-point 0: frame_id 'camera', expected the object poses' frame 'world'")
    assert bad(via_path([(1.0, [0, 0, 0])], frame='map')).startswith("via-point 0: frame_id 'map'")
    assert bad(via_path([(3.5, [0, 0, 0])])) == (
        'via-point 0: time 3.5 s lies outside the trajectory [0, 3] s')
    assert bad(via_path([(1.0, [np.nan, 0, 0])])).startswith('via-point 0: position is not finite')
    assert bad(via_path([(1.0, [0, 0, 0])] * 3), limit=2) == (
        '3 via-points, more than max_via_points = 2')
