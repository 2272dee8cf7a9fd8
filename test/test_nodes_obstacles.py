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
predictor_node with obstacles, as a real process.

~/obstacles steers the Path clear, bad messages are ignored.

One predictor (obstacles_type markers) serves the module, on a 1-mode reaching
model (left detours only), so obstacles have to be avoided by pushing the path;
the PoseArray and MarkerArray readers are checked in-process.
"""

from geometry_msgs.msg import Pose, PoseArray
from msg_adapters.arrays import MessageError, path_to_arrays, stamp_to_ns
from msg_adapters.ros import obstacles_from_markers, obstacles_from_pose_array
import numpy as np
import pytest
from std_msgs.msg import Header
from test_nodes_predictor import assert_path_is_prediction, PHASES, predictor_fixture, Rig
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.core.obstacles import avoid_obstacles, AvoidanceConfig, clearance, Obstacle
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.synthetic_reaching import (
    LEFT,
    nominal_scene,
    REACHING,
    reaching_with_truth,
)
from tp_promp_ros.testing.client import Collector, spin_until, wait_matched
from visualization_msgs.msg import Marker, MarkerArray

TOPICS = {'start': '/start/pose', 'goal': '/goal/pose'}
NAME = 'predictor_node'
CONFIG = AvoidanceConfig()  # the node's defaults: margin 0.02 m, level 0.05, max_sigma 3
ON_LEFT_PATH = (0.55, 0.10, REACHING.hand_height)


def sphere(centre, radius, frame='world', marker_id=0):
    m = Marker(
        header=Header(frame_id=frame),
        ns='cell',
        id=marker_id,
        type=Marker.SPHERE,
        action=Marker.ADD,
    )
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in centre)
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 2.0 * radius
    return m


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    demos = [d.demo for d in reaching_with_truth(20, seed=0) if d.mode == LEFT]
    path = tmp_path_factory.mktemp('model') / 'reaching_left.npz'
    save_model(TPProMP.fit(demos, basis=Basis(n_rbf=8)), path)
    return path


predictor = predictor_fixture('/obstacle_test/model')


@pytest.fixture(scope='module')
def rig(predictor, module_node):
    rig = Rig(module_node, NAME, TOPICS).match_poses()
    rig.obstacles = module_node.create_publisher(MarkerArray, f'/{NAME}/obstacles', 10)
    rig.obstacle_markers = Collector(module_node, MarkerArray, f'/{NAME}/obstacle_markers')
    wait_matched(module_node, rig.obstacles)
    rig.obstacle_markers.wait_publisher()
    return rig


def set_obstacles(rig, proc, markers, expect):
    """
    Publish a MarkerArray on ~/obstacles and wait for the node's log line matching ...

    ... ``expect``.
    """
    since = proc.mark()
    rig.obstacles.publish(MarkerArray(markers=markers))
    return proc.wait_for(expect, 5.0, since)


def expected_mean(model, scene, obstacles):
    return avoid_obstacles(model, scene, obstacles, CONFIG).model.predict(scene, PHASES)[0]


def test_obstacle_on_the_path_moves_the_published_path_clear(rig, model, predictor):
    s = nominal_scene()
    set_obstacles(rig, predictor, [], r'~/obstacles: 0 obstacle')
    plain = model.predict(s, PHASES)[0]
    obstacle = Obstacle(ON_LEFT_PATH, REACHING.obstacle_radius)
    assert (
        clearance(plain, PHASES, [obstacle], model.duration).min() < CONFIG.margin / 2
    )  # plain: too close
    set_obstacles(
        rig,
        predictor,
        [sphere(ON_LEFT_PATH, REACHING.obstacle_radius)],
        r'~/obstacles: 1 obstacle',
    )
    stamp = rig.publish(s)
    path = rig.path_stamped(stamp)
    mean = expected_mean(model, s, [obstacle])
    assert_path_is_prediction(path, mean, stamp, model.duration)
    positions = path_to_arrays(path)[1]
    assert clearance(positions, PHASES, [obstacle], model.duration).min() >= CONFIG.margin - 1e-3
    assert np.abs(positions - plain[:, :3]).max() > 0.01  # it did move
    markers = spin_until_stamped(rig, stamp).markers
    assert markers[0].action == Marker.DELETEALL and [m.type for m in markers[1:]] == [
        Marker.SPHERE,
        Marker.LINE_LIST,
    ]
    assert markers[1].scale.x == pytest.approx(2 * REACHING.obstacle_radius)
    assert markers[2].color.g > markers[2].color.r  # green: >= margin


def spin_until_stamped(rig, stamp):
    def stamped():
        return [
            m
            for m in rig.obstacle_markers.messages
            if stamp_to_ns(m.markers[0].header.stamp) == stamp
        ]

    spin_until(rig.node, stamped, 5.0, f'obstacle markers stamped {stamp}')
    return stamped()[-1]


def test_bad_obstacle_messages_are_logged_and_ignored_and_the_node_keeps_serving(
    rig, model, predictor
):
    s = nominal_scene()
    obstacle = Obstacle(ON_LEFT_PATH, REACHING.obstacle_radius)
    set_obstacles(
        rig,
        predictor,
        [sphere(ON_LEFT_PATH, REACHING.obstacle_radius)],
        r'~/obstacles: 1 obstacle',
    )
    # Not the scene the previous test left published: its poses may still be current, and then
    # the obstacle's own update already published them, so the same scene again would not be.
    first = {**s, 'goal': RigidTransform(s['goal'].A, s['goal'].b + [0.0, 0.01, 0.0])}
    rig.path_stamped(rig.publish(first))
    cube = sphere((0.5, 0.0, 0.1), 0.03)
    cube.type = Marker.CUBE
    for bad, why in (
        ([cube], 'expected a SPHERE'),
        ([sphere((0.5, 0.0, 0.1), 0.03, frame='map')], "frame_id 'map'"),
        ([sphere((np.nan, 0.0, 0.1), 0.03)], 'centre must be 3 finite'),
        ([sphere((0.5, 0.0, 0.1), 0.0)], 'radius must be > 0'),
    ):
        line = set_obstacles(rig, predictor, bad, r'~/obstacles rejected')
        assert 'keeping the previous 1' in line and why in line
    assert rig.silent()  # nothing republished
    moved = {**s, 'goal': RigidTransform(s['goal'].A, s['goal'].b + [0.02, 0.0, 0.0])}
    stamp = rig.publish(moved)  # still serving, obstacle still there
    assert_path_is_prediction(
        rig.path_stamped(stamp), expected_mean(model, moved, [obstacle]), stamp, model.duration
    )


def test_impossible_obstacle_gives_an_empty_path_not_a_colliding_one(rig, model, predictor):
    s = nominal_scene()
    since = predictor.mark()
    set_obstacles(rig, predictor, [sphere((0.55, 0.05, 0.10), 0.3)], r'~/obstacles: 1 obstacle')
    stamp = rig.publish(s)
    predictor.wait_for(
        r'publishing an empty Path: no collision-free prediction within the learned variability',
        5.0,
        since,
    )
    spin_until(
        rig.node,
        lambda: any(
            stamp_to_ns(p.header.stamp) == stamp and not p.poses for p in rig.paths.messages
        ),
        5.0,
        'an empty Path',
    )
    set_obstacles(
        rig, predictor, [], r'~/obstacles: 0 obstacle'
    )  # cleared: the plain prediction again
    stamp = rig.publish(s)
    assert_path_is_prediction(
        rig.path_stamped(stamp), model.predict(s, PHASES)[0], stamp, model.duration
    )


def test_obstacle_readers():
    array = PoseArray(header=Header(frame_id='world'), poses=[Pose(), Pose()])
    array.poses[1].position.x = 0.4
    obstacles = obstacles_from_pose_array(array, 'world', 0.07)
    assert [o.radius for o in obstacles] == [0.07, 0.07] and obstacles[1].centre.tolist() == [
        0.4,
        0.0,
        0.0,
    ]
    with pytest.raises(MessageError, match="frame_id 'map'"):
        obstacles_from_pose_array(PoseArray(header=Header(frame_id='map')), 'world', 0.07)
    ellipsoid = sphere((0.1, 0.2, 0.3), 0.02)
    ellipsoid.scale.y = 0.1
    clear_all = Marker(action=Marker.DELETEALL)
    (o,) = obstacles_from_markers(MarkerArray(markers=[clear_all, ellipsoid]), 'world')
    assert (
        o.radius == pytest.approx(0.05)
        and o.centre.tolist() == [0.1, 0.2, 0.3]
        and o.name == 'cell/0'
    )
    assert obstacles_from_markers(MarkerArray(markers=[clear_all]), 'world') == []
    with pytest.raises(TPProMPError):
        obstacles_from_markers(MarkerArray(markers=[sphere((0.0, np.inf, 0.0), 0.02)]), 'world')
