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

"""predictor_node's parameters changed live and its via-points in ROS time, as a real process."""

import math

from msg_adapters.arrays import path_to_arrays, stamp_to_ns
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import (DescribeParameters, GetParameters, SetParameters,
                                SetParametersAtomically)
from rclpy.parameter import Parameter
from test_nodes_predictor import (
    _goal_request,
    _via_path,
    assert_no_crash,
    assert_path_is_prediction,
    fit,
    PHASES,
    predictor_args,
    Rig,
    scene,
    shifted,
    VIA_STD,
)
from tp_promp_ros.core.demos import ViaPoint
from tp_promp_ros.core.model_file import load_model, save_model
from tp_promp_ros.nodes.parameters import MAX_POINTS, PREDICTOR
from tp_promp_ros.testing import client
from tp_promp_ros.testing.client import call

NAME = 'param_predictor'
INTEGER_RATE = 7  # -p observed_rate:=7, an integer for a double parameter
TOPICS = {f: f'/param/{f}/pose' for f in ('object_a', 'object_b')}


@pytest.fixture(scope='module')
def model(tmp_path_factory):
    path = tmp_path_factory.mktemp('model') / 'model.npz'
    m = fit(31)
    save_model(m, path)
    return m, path


@pytest.fixture(scope='module')
def predictor(launch, model):
    remaps = ['-r', f'__node:={NAME}'] + [
        a for f, t in TOPICS.items() for a in ('-p', f'pose_topics.{f}:={t}')
    ] + ['-p', f'observed_rate:={INTEGER_RATE}', '-p', 'default_orientation:=[0, 0, 0, 1]']
    with launch(predictor_args(model[1], '/param/model', *remaps)) as proc:
        yield proc
        assert_no_crash(proc)


@pytest.fixture(scope='module')
def rig(predictor, module_node):
    return Rig(module_node, NAME, TOPICS).match_poses()


def set_parameters(node, **values):
    """Set each parameter (one by one, as ``ros2 param set`` does); the results."""
    return client.set_parameters(node, f'/{NAME}', **values)


def set_atomically(node, **values):
    """Set the parameters all or none; the one result."""
    request = SetParametersAtomically.Request(
        parameters=[Parameter(n, value=v).to_parameter_msg() for n, v in values.items()]
    )
    return call(
        node, SetParametersAtomically, f'/{NAME}/set_parameters_atomically', request
    ).result


def test_descriptors_carry_the_range_type_and_unit_of_the_table(rig):
    names = ['max_rate', 'n_points', 'collision_level', 'model_dir', 'obstacles_type']
    described = call(
        rig.node,
        DescribeParameters,
        f'/{NAME}/describe_parameters',
        DescribeParameters.Request(names=names),
    ).descriptors
    got = {d.name: d for d in described}
    assert got['max_rate'].floating_point_range[0].from_value == 1e-3
    assert got['max_rate'].floating_point_range[0].to_value == float('inf')
    assert (
        'Unit: Hz.' in got['max_rate'].description
        and 'Range: >= 0.001.' in got['max_rate'].description
    )
    assert (
        got['n_points'].integer_range[0].from_value,
        got['n_points'].integer_range[0].to_value,
    ) == (2, MAX_POINTS)
    assert got['collision_level'].floating_point_range[0].to_value == 0.5
    assert got['model_dir'].read_only and got['obstacles_type'].read_only
    assert not got['max_rate'].read_only
    assert "one of ['markers', 'poses']" in got['obstacles_type'].description


def parameters(node, *names):
    """Return each parameter's ParameterValue message, by name."""
    request = GetParameters.Request(names=list(names))
    values = call(node, GetParameters, f'/{NAME}/get_parameters', request).values
    return dict(zip(names, values))


def test_an_integer_for_a_double_parameter_is_that_double_at_start_up_and_live(rig):
    got = parameters(rig.node, 'observed_rate', 'default_orientation')
    assert got['observed_rate'].type == ParameterType.PARAMETER_DOUBLE
    assert got['observed_rate'].double_value == float(INTEGER_RATE)
    assert got['default_orientation'].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert list(got['default_orientation'].double_array_value) == [0.0, 0.0, 0.0, 1.0]
    # as `ros2 param set` sends 12: an integer, taken as 12.0; still judged by its range
    assert set_parameters(rig.node, observed_rate=12)[0].successful
    assert parameters(rig.node, 'observed_rate')['observed_rate'].double_value == 12.0
    refused = set_parameters(rig.node, observed_rate=-3)[0]
    assert not refused.successful and 'observed_rate' in refused.reason
    assert not set_parameters(rig.node, observed_rate='fast')[0].successful  # a string is not
    assert parameters(rig.node, 'observed_rate')['observed_rate'].double_value == 12.0
    assert set_parameters(rig.node, observed_rate=float(INTEGER_RATE))[0].successful


def test_a_live_parameter_change_takes_effect_and_a_bad_one_is_refused_with_the_reason(
    rig, model, predictor
):
    m = model[0]
    s = scene(81)
    stamp = rig.publish(s)
    assert len(rig.path_stamped(stamp).poses) == len(PHASES)
    rig.clear()
    assert set_parameters(rig.node, n_points=11)[0].successful
    path = rig.paths.wait(1)  # republished at once with the new setting
    stamps, positions, _ = path_to_arrays(path)
    phases = np.linspace(0, 1, 11)
    assert np.abs(positions - m.predict(s, phases)[0][:, :3]).max() < 1e-6
    assert np.array_equal(stamps, stamp + np.rint(phases * m.duration * 1e9).astype(np.int64))

    refused = {
        'max_rate': -1.0,
        'collision_level': 0.5,
        'pose_timeout': 0.0,
        'default_orientation': [0.0, 0.0, 0.0, 2.0],
        'obstacles_type': 'poses',
        'n_points': 1,
        'observed_topic': '/gripper/pose',  # read-only
        'observed_type': 'TransformStamped',
        'observed_rest_time': 0.0,
        'observed_motion_threshold': -0.01,
        'observed_max_speed': float('nan'),
    }
    for name, value in refused.items():
        result = set_parameters(rig.node, **{name: value})[0]
        assert not result.successful, name
        assert result.reason, name
    assert 'unit' in set_parameters(rig.node, default_orientation=[0.0, 0.0, 0.0, 2.0])[0].reason
    assert set_parameters(rig.node, observed_rate=5.0)[0].successful  # live
    # an atomic batch with one bad value changes nothing
    assert not set_atomically(rig.node, n_points=21, max_rate=0.0).successful
    rig.clear()
    stamp = rig.publish(scene(82))
    assert len(rig.path_stamped(stamp).poses) == 11
    assert set_parameters(rig.node, n_points=len(PHASES))[0].successful
    rig.path_stamped(rig.publish(scene(83)))


def test_every_predictor_parameter_spec_states_a_unit_and_its_default_passes_its_range():
    for name, spec in PREDICTOR.items():
        assert spec.unit and spec.meaning, name
        assert spec.reason(name, spec.default) is None, name
    assert PREDICTOR['max_rate'].reason('max_rate', 0.0) == 'max_rate must be >= 0.001, got 0.0'
    # a value the bound admits but that is not a number to work with says why
    assert PREDICTOR['observed_rate'].reason('observed_rate', math.inf) == (
        'observed_rate must be >= 0.001, got inf (not finite)')
    assert (
        PREDICTOR['collision_level'].reason('collision_level', 0.5)
        == 'collision_level must lie in (0, 0.5), got 0.5'
    )


def plan(rig, start=None, goal=None, tolerance=0.0):
    return call(
        rig.node, GetPlan, f'/{NAME}/condition', _goal_request(start, goal, tolerance),
        idempotent=True,
    ).plan


def serve(rig, seed):
    """Publish scene(seed) and wait for its prediction: (scene, its stamp)."""
    s = scene(seed)
    stamp = rig.publish(s)
    rig.path_stamped(stamp)
    return s, stamp


def test_absolute_stamp_via_points_give_the_same_plan_as_time_from_start_ones(
    rig, model, predictor
):
    m = model[0]
    s, stamp = serve(rig, 84)
    plain = m.predict(s, PHASES)[0]
    t_ns = int(round(m.duration / 2 * 1e9))
    target = plain[20] + [0.0, 0.0, 0.03]
    relative = plan(rig, goal=('world', t_ns, target))
    absolute = plan(rig, goal=('world', stamp + t_ns, target))
    expected = m.condition(s, [ViaPoint(t_ns / 1e9 / m.duration, target, std=VIA_STD)]).predict(
        s, PHASES
    )[0]
    assert_path_is_prediction(relative, expected, stamp, m.duration)
    assert_path_is_prediction(absolute, expected, stamp, m.duration)
    # a pose copied from ~/path (absolute stamp) pins the plan there
    copied = relative.poses[30]
    assert stamp_to_ns(copied.header.stamp) > stamp
    again = call(rig.node, GetPlan, f'/{NAME}/condition', GetPlan.Request(goal=copied)).plan
    phase = (stamp_to_ns(copied.header.stamp) - stamp) / 1e9 / m.duration
    position = path_to_arrays(relative)[1][30]
    expected = m.condition(s, [ViaPoint(phase, position, std=VIA_STD)]).predict(s, PHASES)[0]
    assert_path_is_prediction(again, expected, stamp, m.duration)

    # ~/via_points: absolute stamps are resolved against the plan current when they arrive
    rig.clear()
    rig.via.publish(_via_path([(stamp + t_ns, target)]))
    streamed = rig.paths.wait(1)
    expected = m.condition(s, [ViaPoint(t_ns / 1e9 / m.duration, target, std=VIA_STD)]).predict(
        s, PHASES
    )[0]
    assert_path_is_prediction(streamed, expected, stamp, m.duration)
    moved = shifted(s, 'object_b', [0.02, 0, 0])
    later = rig.publish(moved)  # a later plan start: the via-point keeps its time from start
    expected = m.condition(
        moved, [ViaPoint(t_ns / 1e9 / m.duration, target, std=VIA_STD)]
    ).predict(moved, PHASES)[0]
    assert_path_is_prediction(rig.path_stamped(later), expected, later, m.duration)
    rig.clear()
    rig.via.publish(_via_path([]))
    rig.paths.wait(1)


def test_an_empty_frame_id_means_fixed_frame_and_is_noted(rig, model, predictor):
    m = model[0]
    s, stamp = serve(rig, 85)
    plain = m.predict(s, PHASES)[0]
    goal = plain[-1] + [0.0, 0.01, 0.0]
    mark = predictor.mark()
    got = plan(rig, goal=('', 0, goal))
    expected = m.condition(s, [ViaPoint(1.0, goal, std=VIA_STD)]).predict(s, PHASES)[0]
    assert_path_is_prediction(got, expected, stamp, m.duration)
    predictor.wait_for(
        r"~/condition: goal: empty frame_id, taken as fixed_frame 'world'", since=mark
    )
    predictor.wait_for(r'~/condition: plan of 41 poses through 1 via-point\(s\)', since=mark)

    rig.clear()
    t_ns = int(round(m.duration / 2 * 1e9))
    rig.via.publish(_via_path([(t_ns, plain[20])], frame=''))
    expected = m.condition(s, [ViaPoint(0.5, plain[20], std=VIA_STD)]).predict(s, PHASES)[0]
    assert_path_is_prediction(rig.paths.wait(1), expected, stamp, m.duration)
    predictor.wait_for(
        r"~/via_points: via-point 0: empty frame_id, taken as fixed_frame 'world'", since=mark
    )
    rig.clear()
    rig.via.publish(_via_path([]))
    rig.paths.wait(1)


def test_a_via_point_outside_the_learned_variability_is_warned_about_with_its_distance(
    rig, model, predictor
):
    m = model[0]
    s, stamp = serve(rig, 86)
    mean, cov = m.predict(s, np.array([1.0]))
    gap = np.array([0.0, 0.0, 2.0])
    far = mean[0, :3] + gap
    sigma = np.sqrt(gap @ np.linalg.solve(cov[0, :3, :3], gap))  # Mahalanobis, learned std
    mark = predictor.mark()
    assert len(plan(rig, goal=('world', 0, far)).poses) == len(PHASES)
    line = predictor.wait_for(
        r'~/condition: via-point 0 lies [\d.]+ learned standard deviations', since=mark
    )
    distance = float(line.split(' lies ')[1].split()[0])
    assert distance > 3 and abs(distance - sigma) < 0.051 + 1e-3 * sigma, (line, sigma)
    near = mean[0, :3]
    mark = predictor.mark()
    plan(rig, goal=('world', 0, near))
    predictor.wait_for(r'~/condition: plan of', since=mark)
    assert not predictor.lines_matching('learned standard deviations', since=mark)


def test_the_learner_refuses_a_bad_value_and_its_next_train_reads_the_new_one(
    tmp_path, launch, node
):
    from std_srvs.srv import Trigger
    from test_nodes_learner import AS_RECORDED, learner_args, N_RBF, write_demos
    from tp_promp_ros.core.tppromp import TPProMP
    from tp_promp_ros.datasets.synthetic import pick_and_place
    write_demos(tmp_path / 'bags', pick_and_place(6, seed=21))
    model_file = tmp_path / 'model.npz'
    # -p sample_rate:=0, an integer for the double: taken as 0.0 (the default)
    with launch(learner_args(tmp_path / 'bags', model_file, *AS_RECORDED,
                             '-p', 'sample_rate:=0')):
        assert load_model(model_file, TPProMP).basis.n_rbf == N_RBF
        request = SetParameters.Request(parameters=[
            Parameter('n_rbf', value=0).to_parameter_msg(),
            Parameter('learner', value='gmm').to_parameter_msg(),
            Parameter('model_path', value=str(tmp_path / 'elsewhere.npz')).to_parameter_msg(),
            Parameter('n_rbf', value=5).to_parameter_msg(),
            Parameter('sample_rate', value=0).to_parameter_msg()])
        results = call(node, SetParameters, '/learner_node/set_parameters', request).results
        assert [r.successful for r in results] == [False, False, False, True, True]
        value = call(node, GetParameters, '/learner_node/get_parameters',
                     GetParameters.Request(names=['sample_rate'])).values[0]
        assert (value.type, value.double_value) == (ParameterType.PARAMETER_DOUBLE, 0.0)
        # the descriptor's range, enforced by rclpy itself
        assert 'Parameter n_rbf out of range. Min: 1' in results[0].reason
        assert "learner must be one of ['em', 'ridge'], got 'gmm'" in results[1].reason
        reply = call(node, Trigger, '/learner_node/train', Trigger.Request(), timeout=60.0)
        assert reply.success, reply.message
        assert load_model(model_file, TPProMP).basis.n_rbf == 5
        assert not (tmp_path / 'elsewhere.npz').exists()
