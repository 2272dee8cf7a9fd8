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

"""The predictor's scene and settings (nodes/scene.py) without rclpy."""

import subprocess
import sys

from msg_adapters.bags import POSE_STAMPED, pose_stamped, TYPESTORE
import numpy as np
import pytest
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.nodes.parameters import PREDICTOR
from tp_promp_ros.nodes.scene import (BadPose, NotReady, ObjectPose, read_pose, Scene, Settings,
                                      Waiting)

S = 1_000_000_000  # ns
DEFAULTS = {n: s.default for n, s in PREDICTOR.items()}


def test_the_scene_settings_model_source_and_observed_modules_never_import_rclpy():
    code = ('import sys\n'
            'import tp_promp_ros.nodes.scene, tp_promp_ros.nodes.model_source\n'
            'import tp_promp_ros.nodes.observed\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'geometry_msgs', 'nav_msgs', 'std_msgs', 'visualization_msgs'))\n"
            'print(bad); sys.exit(1 if bad else 0)\n')
    run = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr


def test_settings_are_the_parameter_values_checked_and_changed_as_a_whole():
    settings = Settings.of(DEFAULTS)
    assert (settings.max_rate, settings.n_points, settings.pose_timeout) == (50.0, 100, 1.0)
    assert settings.phases.tolist() == np.linspace(0, 1, 100).tolist()
    assert settings.avoidance.margin == DEFAULTS['obstacle_margin']
    changed = settings.changed({'n_points': 7, 'obstacle_margin': 0.1,
                                'default_orientation': [0.0, 0.0, 0.6, 0.8]})
    assert changed.n_points == 7 and changed.avoidance.margin == 0.1
    assert changed.avoidance.level == settings.avoidance.level
    assert np.allclose(changed.default_orientation, [0.0, 0.0, 0.6, 0.8], atol=1e-15)
    assert settings.n_points == 100  # frozen: a change is a new value
    with pytest.raises(TPProMPError, match=r'^max_rate must be >= 0.001, got 0.0$'):
        settings.changed({'max_rate': 0.0})
    with pytest.raises(TPProMPError, match='default_orientation: expected a unit quaternion'):
        settings.changed({'default_orientation': [0.0, 0.0, 0.0, 2.0]})
    unit = settings.changed({'default_orientation': [0.0, 0.0, 0.6, 0.8 * (1 + 1e-4)]})
    assert np.isclose(np.linalg.norm(unit.default_orientation), 1.0, atol=1e-15)


def pose(x, stamp_s=10, received_s=10):
    q = np.array([0.0, 0.0, 0.0, 1.0])
    return ObjectPose.of(RigidTransform.from_pose([x, 0.0, 0.0], q), q, stamp_s * S,
                         received_s * S)


def test_the_scene_is_current_only_with_every_pose_fresh():
    scene = Scene()
    with pytest.raises(Waiting, match='no model loaded'):
        scene.current(None, 10 * S, 1.0)
    scene.poses['a'] = pose(0.1)
    with pytest.raises(Waiting, match=r"no pose yet for \['b'\]"):
        scene.current(('a', 'b'), 10 * S, 1.0)
    scene.poses['b'] = pose(0.5, stamp_s=12, received_s=11)
    poses, start_ns = scene.current(('a', 'b'), 11 * S, 1.0)
    assert start_ns == 12 * S and poses['b'].b.tolist() == [0.5, 0.0, 0.0]
    with pytest.raises(NotReady, match=r'stale pose \(a 1.50 s old; pose_timeout 1.0 s\)'):
        scene.current(('a', 'b'), 11 * S + S // 2, 1.0)
    assert scene.of(('a', 'c')) == (None, None)
    scene.keep(('b',))
    assert list(scene.poses) == ['b']


def test_a_clock_jump_back_makes_the_held_poses_received_now():
    scene = Scene()
    scene.poses['a'] = pose(0.1, received_s=1000)
    assert scene.tick(1000 * S) == 0
    assert scene.tick(10 * S) == 990 * S
    assert scene.poses['a'].received_ns == 10 * S
    assert scene.current(('a',), 10 * S, 1.0)[1] == 10 * S  # the stamp is kept
    assert scene.tick(11 * S) == 0


def test_poses_received_before_the_clock_started_count_as_received_when_it_does():
    scene = Scene()
    scene.poses['a'] = pose(0.1, received_s=0)  # use_sim_time, no /clock yet: ROS time 0
    assert scene.tick(0) == 0 and scene.poses['a'].received_ns == 0
    scene.poses['b'] = pose(0.2, received_s=1000)
    assert scene.tick(1000 * S) == 0
    assert scene.poses['a'].received_ns == 1000 * S and scene.poses['b'].received_ns == 1000 * S
    assert scene.current(('a', 'b'), 1000 * S + S // 2, 1.0)[1] == 10 * S
    assert scene.tick(1002 * S) == 0 and scene.poses['a'].received_ns == 1000 * S


def test_a_prediction_is_due_when_an_object_moved_since_the_last_published():
    scene, settings = Scene(), Settings.of(DEFAULTS)
    scene.poses['a'] = pose(0.1)
    assert scene.due(('a',), settings)  # nothing published yet
    scene.published_at(('a',), 10 * S)
    assert not scene.due(('a',), settings)
    assert scene.rate.wait(10 * S, settings.max_rate) == pytest.approx(0.02)
    scene.poses['a'] = pose(0.1 + 0.9 * settings.min_motion)
    assert not scene.due(('a',), settings)
    scene.poses['a'] = pose(0.1 + 1.1 * settings.min_motion)
    assert scene.due(('a',), settings)


def raw_pose(frame_id='world', position=(0.1, 0.2, 0.3), quaternion=(0, 0, 0, 1), t_ns=5 * S):
    return bytes(TYPESTORE.serialize_cdr(pose_stamped(t_ns, frame_id, position, quaternion),
                                         POSE_STAMPED))


def test_read_pose_checks_frame_values_and_stamps_and_says_why():
    got = read_pose(raw_pose(), 'a', 'world', 2.0, 7 * S)
    assert (got.stamp_ns, got.received_ns, got.position) == (5 * S, 7 * S, (0.1, 0.2, 0.3))
    cases = [
        (raw_pose()[:10], 'unreadable'),
        (raw_pose(frame_id='map'), 'frame_id'),
        (raw_pose(position=(np.nan, 0, 0)), 'invalid'),
        (raw_pose(quaternion=(0, 0, 0, 0)), 'invalid'),
        (raw_pose(t_ns=(2 ** 31 - 1) * S), 'stamp'),  # + 2 s: past a Time
    ]
    for raw, kind in cases:
        with pytest.raises(BadPose) as info:
            read_pose(raw, 'a', 'world', 2.0, 7 * S)
        assert info.value.kind == kind and str(info.value).endswith('; ignored'), kind
    with pytest.raises(BadPose, match=r"^a: pose in frame 'map', expected fixed_frame 'world'"):
        read_pose(raw_pose(frame_id='map'), 'a', 'world', 2.0, 7 * S)
