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

"""The predictor's republish rule (inputs.moved) on ObjectPoses, without a node."""

import numpy as np
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.nodes.inputs import moved, ObjectPose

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


def test_a_flipped_quaternion_is_the_same_orientation():
    assert not changed(b=pose([0.5, 0.0, 0.0], 0.3, sign=-1.0))


def test_object_poses_keep_the_transform_and_a_unit_quaternion():
    q = np.array([0.0, 0.0, 0.6, 0.8]) * (1 + 1e-7)  # within the core's unit-norm tolerance
    T = RigidTransform.from_pose([1.0, 2.0, 3.0], q)
    p = ObjectPose.of(T, q, 5, 7)
    assert p.transform is T and (p.stamp_ns, p.received_ns) == (5, 7)
    assert p.position == (1.0, 2.0, 3.0)
    assert np.allclose(p.quaternion, [0.0, 0.0, 0.6, 0.8], atol=1e-15)
