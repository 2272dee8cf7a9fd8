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
predictor_node and learner_node against hostile input, as real processes.

Every case: the node stays alive, logs the reason, and publishes neither a
non-finite Path nor one changed by the rejected input.  One predictor serves
the module, with its own name and topics; its model directory is the
module's ``trusted`` folder.
"""

import json
import os
import time

from msg_adapters.arrays import MAX_STAMP_NS, path_to_arrays, stamp_to_ns
from msg_adapters.ros import pose_stamped_msg
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rclpy.qos import QoSProfile
from std_msgs.msg import String
from std_srvs.srv import Trigger
from test_model_file import write
from test_nodes_obstacles import sphere
from test_nodes_predictor import (
    _goal_request,
    _via_path,
    assert_no_crash,
    assert_path_is_prediction,
    fit,
    PHASES,
    POSE_TIMEOUT,
    predictor_args,
    Rig,
    scene,
    send_mid_via_point,
    shifted,
)
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.demos import ViaPoint
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.synthetic import pick_and_place
from tp_promp_ros.nodes.common import LATCHED
from tp_promp_ros.nodes.parameters import MAX_POINTS
from tp_promp_ros.testing.client import (call, CLIENT_QOS, set_parameters, spin_for,
                                         spin_until, wait_matched)
from visualization_msgs.msg import MarkerArray

NAME = 'hard_predictor'
TOPICS = {f: f'/hard/{f}/pose' for f in ('object_a', 'object_b')}
MODEL_TOPIC = '/hard/model'


@pytest.fixture(scope='module')
def trusted(tmp_path_factory):
    return tmp_path_factory.mktemp('trusted')


@pytest.fixture(scope='module')
def model(trusted):
    m = fit(31)
    save_model(m, trusted / 'model.npz')
    return m


@pytest.fixture(scope='module')
def parts(model, trusted):
    with np.load(trusted / 'model.npz') as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope='module')
def predictor(launch, model, trusted):
    remaps = [
        '-r',
        f'__node:={NAME}',
        *(a for f, t in TOPICS.items() for a in ('-p', f'pose_topics.{f}:={t}')),
    ]
    with launch(predictor_args(trusted / 'model.npz', MODEL_TOPIC, *remaps)) as proc:
        yield proc
        assert_no_crash(proc)


@pytest.fixture(scope='module')
def rig(predictor, module_node):
    rig = Rig(module_node, NAME, TOPICS).match_poses()
    rig.announce = module_node.create_publisher(String, MODEL_TOPIC, LATCHED)
    wait_matched(module_node, rig.announce)
    return rig


def all_finite(rig):
    """Every Path and PoseArray received so far has finite poses (and no wrapped stamp)."""
    for path in rig.paths.messages:
        stamps, positions, quats = path_to_arrays(path)
        assert np.all(np.isfinite(positions)) and np.all(np.isfinite(quats)), path
        assert len(stamps) < 2 or np.all(np.diff(stamps) > 0), stamps
    for array in rig.arrays.messages:
        assert all(
            np.isfinite([p.position.x, p.position.y, p.position.z]).all() for p in array.poses
        )
    return True


def still_serves(rig, model, seed, vias=()):
    """
    Return a new scene gets the prediction of ``model`` (conditioned on ``vias``).

    Nothing rejected leaked in.
    """
    s = scene(seed)
    stamp = rig.publish(s)
    expected = model.condition(s, list(vias)) if vias else model
    assert_path_is_prediction(
        rig.path_stamped(stamp), expected.predict(s, PHASES)[0], stamp, model.duration
    )
    assert all_finite(rig)


def announce_fails(rig, predictor, path, reason):
    mark = predictor.mark()
    rig.announce.publish(String(data=str(path)))
    line = predictor.wait_for(
        rf'{MODEL_TOPIC}: model load failed, keeping the current model: .*{reason}', since=mark
    )
    assert line.startswith('[ERROR]'), line


# -- 1. a corrupt model is never served
# ------------------------------------------------------------
def changed(array, index, value):
    out = array.copy()
    out[index] = value
    return out


@pytest.mark.parametrize(
    'seed, change, reason',
    [
        (
            10,
            lambda p: {'noise_var': changed(p['noise_var'], (0, 1), np.inf)},
            r'noise_var: not finite',
        ),
        # above the diagonal only: Cholesky never reads it, the prediction does
        (
            11,
            lambda p: {'cov_w': changed(p['cov_w'], (0, 2, 30), p['cov_w'][0, 2, 30] + 0.05)},
            r'cov_w\[0\]: not symmetric',
        ),
        (
            12,
            lambda p: {'meta_duration_s': float('nan')},
            r'meta.duration_s: expected a duration',
        ),
        (13, lambda p: {'meta_duration_s': 0.0}, r'meta.duration_s: expected a duration'),
        (14, lambda p: {'meta_duration_s': -3.0}, r'meta.duration_s: expected a duration'),
        (15, lambda p: {'meta_duration_s': 1e12}, r'meta.duration_s: expected a duration'),
        (
            16,
            lambda p: {'padding': np.zeros(1000)},
            r"member\(s\) \['padding'\] are not part of model format version \d",
        ),
        # a valid file whose prediction is absurd: refused by the trial prediction
        (
            17,
            lambda p: {'mean_w': p['mean_w'] * 1e200},
            r'bad_17.npz: a prediction with this model fails: prediction: .* m lies outside the '
            r'accepted range',
        ),
    ],
)
def test_a_corrupt_model_is_rejected_and_the_previous_one_keeps_serving(
    rig, predictor, model, parts, trusted, seed, change, reason
):
    rig.path_stamped(rig.publish(scene(seed)))
    bad = write(trusted / f'bad_{seed}.npz', parts, **change(parts))
    rig.clear()
    announce_fails(rig, predictor, bad, reason)
    assert rig.silent()
    still_serves(rig, model, seed + 100)


# -- 2. a NaN path from finite input
# ------------------------------------------------------------------
def test_an_object_far_out_gives_no_path_and_a_warning(rig, predictor, model):
    s = scene(20)
    rig.path_stamped(rig.publish(s))
    mark = predictor.mark()
    rig.clear()
    rig.stamp += 1_000_000
    rig.pubs['object_a'].publish(
        pose_stamped_msg([1e305, 0.2, 0.0], [0, 0, 0, 1], 'world', rig.stamp)
    )
    predictor.wait_for(
        r'object_a position: 1e\+305 m lies outside the accepted range \[-1e\+06, 1e\+06\] m; '
        r'ignored',
        since=mark,
    )
    assert rig.silent() and all_finite(rig)
    still_serves(rig, model, 21)


# -- 3. bounded work per message
# -------------------------------------------------------------------
def test_a_via_point_flood_is_rejected_and_the_previous_via_points_stay(rig, predictor, model):
    s, stamp, t_ns, target = send_mid_via_point(rig, model, 30, 0.03)
    rig.path_stamped(stamp)
    mark = predictor.mark()
    flood = _via_path([(int(k * model.duration / 1000 * 1e9), target) for k in range(1000)])
    rig.clear()
    rig.via.publish(flood)
    predictor.wait_for(
        r'~/via_points rejected, keeping the previous 1: 1000 via-points, more than '
        r'max_via_points = 20',
        since=mark,
    )
    assert rig.silent()
    via = ViaPoint(t_ns / 1e9 / model.duration, target, std=0.005)
    still_serves(rig, model, 31, vias=[via])
    rig.via.publish(Path())
    rig.paths.wait(1)


def test_an_obstacle_flood_is_rejected(rig, predictor, model):
    pub = rig.node.create_publisher(MarkerArray, f'/{NAME}/obstacles', 10)
    wait_matched(rig.node, pub)
    mark = predictor.mark()
    pub.publish(
        MarkerArray(markers=[sphere([5.0, 5.0, float(k)], 0.01, marker_id=k) for k in range(500)])
    )
    predictor.wait_for(
        r'~/obstacles rejected, keeping the previous 0: 500 obstacles, '
        r'more than max_obstacles = 8',
        since=mark,
    )
    still_serves(rig, model, 32)


def test_a_burst_of_condition_calls_is_answered_in_full(rig, predictor, model):
    s = scene(40)
    stamp = rig.publish(s)
    rig.path_stamped(stamp)
    plain = model.predict(s, PHASES)[0]
    # The client's own request history is deep enough for the burst: what is tested is the server's
    # queue.
    client = rig.node.create_client(
        GetPlan, f'/{NAME}/condition', qos_profile=QoSProfile(depth=100)
    )
    try:
        assert client.wait_for_service(timeout_sec=10.0)
        goals = [plain[-1] + [0.0, 0.001 * k, 0.0] for k in range(60)]
        futures = [client.call_async(_goal_request(goal=('world', 0, g))) for g in goals]
        stamps = {stamp}
        deadline = time.monotonic() + 60.0
        while not all(f.done() for f in futures):  # the same scene kept fresh meanwhile
            answered = sum(f.done() for f in futures)
            assert time.monotonic() < deadline, f'{answered} of 60 ~/condition calls answered'
            before = rig.stamp  # every pose's stamp: an answer between two carries the first's
            stamps.update(range(before + 1_000_000, rig.publish(s) + 1, 1_000_000))
            spin_for(rig.node, 0.1)
        plans = [f.result().plan for f in futures]
    finally:
        rig.node.destroy_client(client)
    assert all(len(p.poses) == len(PHASES) for p in plans)
    for g, p in zip(goals[::15], plans[::15]):  # and each is the plan for its own goal
        expected = model.condition(s, [ViaPoint(1.0, g, std=0.005)]).predict(s, PHASES)[0]
        assert stamp_to_ns(p.header.stamp) in stamps
        assert_path_is_prediction(p, expected, stamp_to_ns(p.header.stamp), model.duration)


# -- 4. files chosen by strangers
# ------------------------------------------------------------------
def test_models_outside_the_model_directory_are_refused(rig, predictor, model, trusted, tmp_path):
    stranger = fit(44)
    save_model(stranger, tmp_path / 'elsewhere.npz')
    rig.path_stamped(rig.publish(scene(50)))
    announce_fails(rig, predictor, tmp_path / 'elsewhere.npz', r'outside the model directory')
    announce_fails(
        rig,
        predictor,
        f'{trusted}/../{tmp_path.name}/elsewhere.npz',
        r'outside the model directory',
    )
    link = trusted / 'link.npz'
    link.symlink_to(tmp_path / 'elsewhere.npz')
    announce_fails(rig, predictor, link, r'outside the model directory')
    still_serves(rig, model, 51)


def test_a_fifo_in_the_model_directory_is_refused_at_once(rig, predictor, model, trusted):
    fifo = trusted / 'fifo.npz'
    os.mkfifo(fifo)
    try:
        announce_fails(rig, predictor, fifo, r'is a FIFO, not a regular file')
        still_serves(rig, model, 52)
    finally:
        try:  # a node blocked in open() (the old behaviour) is let go
            os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        except OSError:  # no reader: nothing blocked
            pass
        fifo.unlink()


def set_parameter(node, name, target, value):
    return set_parameters(node, f'/{name}', **{target: value})[0]


def test_set_parameters_cannot_redirect_the_model_files(rig, predictor, model, trusted, tmp_path):
    save_model(fit(45), tmp_path / 'other.npz')
    assert not set_parameter(rig.node, NAME, 'model_dir', str(tmp_path)).successful
    assert set_parameter(rig.node, NAME, 'model_path', str(tmp_path / 'other.npz')).successful
    mark = predictor.mark()
    reply = call(rig.node, Trigger, f'/{NAME}/reload', Trigger.Request(), idempotent=True)
    assert not reply.success and 'outside the model directory' in reply.message
    predictor.wait_for(
        r'\[ERROR\].*~/reload: model load failed, keeping the current model', since=mark
    )
    assert set_parameter(rig.node, NAME, 'model_path', str(trusted / 'model.npz')).successful
    still_serves(rig, model, 53)


# -- 4b. every value a parameter may take is one the node works with
# ------------------------------------------------------
@pytest.mark.parametrize(
    'seed, name, value, reason',
    [
        # was: a one-shot timer of 1e21 ns, TypeError in the callback, exit status 1
        (80, 'max_rate', 1e-12, 'Parameter max_rate out of range Min: 0.001, Max: inf'),
        (81, 'via_point_std', 1e-12, 'out of range Min: 1e-09, Max: 1000000.0, value: 1e-12'),
        (82, 'via_point_std', 1e7, 'out of range Min: 1e-09, Max: 1000000.0, value: 10000000.0'),
        (83, 'obstacle_margin', 1e300, 'obstacle_margin out of range Min: 0.0, Max: 1000.0'),
        (84, 'n_points', MAX_POINTS, f'n_points {MAX_POINTS} x 72 model weights with up to 22 '
                                     'via-points would take about'),
        (85, 'max_via_points', 10000, 'Trying to set a read-only parameter: max_via_points.'),
        (86, 'max_obstacles', 10000, 'Trying to set a read-only parameter: max_obstacles.'),
    ],
)
def test_a_value_the_node_cannot_work_with_is_refused_with_the_reason(
    rig, predictor, model, seed, name, value, reason
):
    result = set_parameter(rig.node, NAME, name, value)
    assert not result.successful and reason in result.reason, result.reason
    assert predictor.alive()
    still_serves(rig, model, seed)


def test_the_extremes_of_via_point_std_still_give_a_path_through_the_via_point(
    rig, predictor, model
):
    try:
        # the core's range: exact through the point, and ignoring it
        for seed, std in ((71, 1e-9), (77, 1e6)):
            assert set_parameter(rig.node, NAME, 'via_point_std', std).successful
            s, stamp, t_ns, target = send_mid_via_point(rig, model, seed, 0.03)
            path = rig.path_stamped(stamp)
            vias = [ViaPoint(t_ns / 1e9 / model.duration, target, std=std)]
            assert_path_is_prediction(
                path, model.condition(s, vias).predict(s, PHASES)[0], stamp, model.duration
            )
            rig.via.publish(Path())
            rig.paths.wait(1)
    finally:
        assert set_parameter(rig.node, NAME, 'via_point_std', 0.005).successful


def test_the_largest_obstacle_margin_gives_an_empty_path_not_silence(rig, predictor, model):
    pub = rig.node.create_publisher(MarkerArray, f'/{NAME}/obstacles', 10)
    wait_matched(rig.node, pub)
    s = scene(72)
    rig.path_stamped(rig.publish(s))
    mean = model.predict(s, PHASES)[0]
    try:
        assert set_parameter(rig.node, NAME, 'obstacle_margin', 1e3).successful
        pub.publish(MarkerArray(markers=[sphere(mean[20, :3] + [0, 0, 0.05], 0.02)]))
        # no mode keeps 1 km clear: an empty Path (before: no Path at all, a WARN)
        spin_until(rig.node, lambda: any(not p.poses for p in rig.paths.messages), 5.0,
                   'an empty Path')
    finally:
        pub.publish(MarkerArray())
        assert set_parameter(rig.node, NAME, 'obstacle_margin', 0.02).successful
    rig.paths.wait(2)
    still_serves(rig, model, 73)


def test_a_model_over_the_work_budget_is_refused_at_load_and_reload(
    rig, predictor, model, trusted
):
    big = TPProMP.fit(pick_and_place(6, seed=31), basis=Basis(n_rbf=200), learner='ridge')
    save_model(big, trusted / 'big.npz')  # 1224 weights: 41 points x 1224^2 is over the budget
    reason = r'big.npz: n_points 41 x 1224 model weights .* over the 50 ms budget'
    announce_fails(rig, predictor, trusted / 'big.npz', reason)
    assert set_parameter(rig.node, NAME, 'model_path', str(trusted / 'big.npz')).successful
    try:
        reply = call(rig.node, Trigger, f'/{NAME}/reload', Trigger.Request(), idempotent=True)
        assert not reply.success and 'over the 50 ms budget' in reply.message
    finally:
        assert set_parameter(rig.node, NAME, 'model_path', str(trusted / 'model.npz')).successful
    still_serves(rig, model, 74)


def test_a_newline_in_a_model_path_cannot_forge_a_log_line(rig, predictor, model, trusted):
    forged = f'{trusted}/none.npz\n[INFO] [1700000000.000000000] [{NAME}]: loaded model x.npz'
    mark = predictor.mark()
    rig.announce.publish(String(data=forged))
    line = predictor.wait_for(r'model load failed', since=mark)
    assert line.startswith('[ERROR]') and '\\n[INFO] [1700000000.000000000]' in line, line
    assert not predictor.lines_matching(r'^\[INFO\] \[1700000000', since=mark)
    still_serves(rig, model, 75)


def test_every_condition_call_is_answered_with_the_documented_client(rig, predictor, model):
    s = scene(76)
    stamp = rig.publish(s)
    rig.path_stamped(stamp)
    goal = model.predict(s, PHASES)[0][-1]
    # the subject is the answers, not staleness: at load 3+ the burst outlasted pose_timeout
    # (0.6 s) between two pose callbacks once, and the calls after it got empty plans
    assert set_parameters(rig.node, f'/{NAME}', pose_timeout=30.0)[0].successful
    # 100 calls in flight, the server's default queue depth (rclpy's client QoS: 64 answered)
    client = rig.node.create_client(GetPlan, f'/{NAME}/condition', qos_profile=CLIENT_QOS)
    try:
        assert client.wait_for_service(timeout_sec=10.0)
        futures = [
            client.call_async(_goal_request(goal=('world', 0, goal + [0, 0.001 * k, 0])))
            for k in range(100)
        ]
        deadline = time.monotonic() + 60.0
        while not all(f.done() for f in futures) and time.monotonic() < deadline:
            rig.publish(s)  # the scene kept fresh meanwhile
            spin_for(rig.node, 0.1)
        assert sum(f.done() for f in futures) == 100
    finally:
        rig.node.destroy_client(client)
        assert set_parameters(rig.node, f'/{NAME}', pose_timeout=POSE_TIMEOUT)[0].successful
    assert all(len(f.result().plan.poses) == len(PHASES) for f in futures)
    # a new client calling right after wait_for_service (once: 73-88 of 100 answered);
    # tolerance 1e-9 m arrives as float32 9.99999972e-10: still the core's smallest std
    for k in range(10):
        rig.publish(s)
        request = _goal_request(goal=('world', 0, goal), tolerance=1e-9)
        plan = call(rig.node, GetPlan, f'/{NAME}/condition', request, idempotent=True).plan
        assert len(plan.poses) == len(PHASES), k
        assert np.abs(np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z]
                                for p in plan.poses[-1:]]) - goal[:3]).max() < 1e-6


# -- 5. stamps
# -----------------------------------------------------------------------------------------
def test_a_pose_stamp_whose_path_would_end_beyond_int32_seconds_is_rejected(rig, predictor, model):
    s = scene(60)
    rig.path_stamped(rig.publish(s))
    mark = predictor.mark()
    rig.clear()
    late = MAX_STAMP_NS - 1_000_000_000  # the Path would end ~2 s after 2038-01-19
    moved = shifted(s, 'object_a', [0.02, 0, 0])['object_a']
    rig.pubs['object_a'].publish(pose_stamped_msg(moved.b, moved.quaternion, 'world', late))
    predictor.wait_for(
        r'object_a: Path from this pose: stamp 2147483\d+\.\d+ s lies outside what '
        r'builtin_interfaces/Time holds',
        since=mark,
    )
    assert rig.silent() and all_finite(rig)
    still_serves(rig, model, 61)


# -- learner: its output file is fixed at start
# ------------------------------------------------------
def test_the_learners_model_path_cannot_be_changed_at_runtime(tmp_path, launch, node):
    from test_nodes_learner import AS_RECORDED, learner_args, write_demos
    from tp_promp_ros.datasets.synthetic import pick_and_place

    write_demos(tmp_path / 'bags', pick_and_place(4, seed=2))  # min_demos = 4
    victim = tmp_path / 'victim.txt'
    victim.write_text('precious')
    with launch(
        learner_args(
            tmp_path / 'bags', tmp_path / 'model.npz', *AS_RECORDED, '-r', '__node:=hard_learner'
        )
    ) as proc:
        result = set_parameter(node, 'hard_learner', 'model_path', str(victim))
        assert not result.successful and 'read-only' in result.reason
        reply = call(node, Trigger, '/hard_learner/train', Trigger.Request(), timeout=60.0)
        assert reply.success and str(tmp_path / 'model.npz') in reply.message
        assert victim.read_text() == 'precious'
        assert proc.alive()
    assert (
        json.loads(str(np.load(tmp_path / 'model.npz')['meta']))['format'] == 'tp_promp_ros.model'
    )
