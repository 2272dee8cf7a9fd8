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
Fuzz predictor_node with FUZZ_INPUTS random inputs.

Random finite and non-finite PoseStamped, via-point Paths, obstacle MarkerArrays, model files and
~/condition requests, and an observed gripper on a slow sweep among fuzzed poses; every output
must stay finite.

The generator is seeded and the inputs counted, so a failure reproduces.  Afterwards the node must
be alive, must never have hit its catch-all guard, and must serve a clean
scene with the model it was last told to load.
"""

from geometry_msgs.msg import PoseArray, PoseStamped
from msg_adapters.arrays import MAX_STAMP_NS, path_to_arrays, stamp_to_ns
from msg_adapters.ros import pose_stamped_msg
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray, Header, String
from test_model_file import write
from test_nodes_predictor import (
    assert_no_crash,
    assert_path_is_prediction,
    fit,
    PHASES,
    POSE_TIMEOUT,
    predictor_args,
    scene,
)
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.nodes.common import LATCHED
from tp_promp_ros.testing.client import (Collector, latched_reader, spin_for, spin_until,
                                         wait_matched)
from visualization_msgs.msg import Marker, MarkerArray

NAME = 'fuzz_predictor'
OBJECTS = ('object_a', 'object_b')
TOPICS = {o: f'/fuzz/{o}/pose' for o in OBJECTS}
MODEL_TOPIC = '/fuzz/model'
GRIPPER_TOPIC = '/fuzz/gripper'
#: Random inputs sent, ~0.01 s apart (a count, not a duration: the same inputs on any machine).
FUZZ_INPUTS = 400
#: Values a fuzzed number is drawn from besides ordinary ones: non-finite, beyond the accepted
#: range, extremes.
SPECIAL = (np.nan, np.inf, -np.inf, 1e305, -1e7, 1e-300, 0.0, 2.0**31)


@pytest.fixture(scope='module')
def trusted(tmp_path_factory):
    folder = tmp_path_factory.mktemp('fuzz_models')
    save_model(fit(31), folder / 'a.npz')
    save_model(fit(32, learner='ridge'), folder / 'b.npz')
    return folder


def number(rng, ordinary):
    return float(rng.choice(SPECIAL)) if rng.random() < 0.15 else float(ordinary)


def vector(rng, centre, spread):
    return [number(rng, c + rng.normal(0, spread)) for c in centre]


def stamp_msg(header, rng, ordinary_ns):
    choice = rng.random()
    t = (
        ordinary_ns
        if choice < 0.8
        else int(rng.choice([0, MAX_STAMP_NS - 10**9, MAX_STAMP_NS, 10**9]))
    )
    header.stamp.sec, header.stamp.nanosec = divmod(int(t), 1_000_000_000)
    if choice > 0.97:
        header.stamp.sec = -5


def pose(rng, stamp_ns):
    msg = PoseStamped()
    stamp_msg(msg.header, rng, stamp_ns)
    msg.header.frame_id = 'world' if rng.random() < 0.9 else str(rng.choice(['camera', '']))
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = vector(
        rng, (0.5, 0.0, 0.1), 0.2
    )
    q = rng.normal(size=4)
    q = q / np.linalg.norm(q) * (1.0 if rng.random() < 0.9 else rng.choice([0.0, 2.0, np.nan]))
    (
        msg.pose.orientation.x,
        msg.pose.orientation.y,
        msg.pose.orientation.z,
        msg.pose.orientation.w,
    ) = map(float, q)
    return msg


def gripper(rng, stamp_ns, k):
    """Return the k-th gripper pose: on a sweep at up to 0.4 m/s, now and then a fuzzed one."""
    if rng.random() < 0.3:
        return pose(rng, stamp_ns)
    x = 0.3 + 0.2 * (1.0 - np.cos(2.0 * np.pi * k / 60.0))  # back and forth, slow at the turns
    return pose_stamped_msg([x, 0.1, 0.2], [0.0, 0.0, 0.0, 1.0], 'world', stamp_ns)


def via_path(rng, duration):
    path = Path(header=Header(frame_id='world' if rng.random() < 0.9 else 'camera'))
    for _ in range(int(rng.choice([0, 1, 2, 3, 25]))):
        ps = PoseStamped()
        stamp_msg(
            ps.header,
            rng,
            int(rng.uniform(-0.2, 1.2) * duration * 1e9) if rng.random() < 0.95 else 0,
        )
        ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = vector(
            rng, (0.5, 0.0, 0.2), 0.1
        )
        ps.pose.orientation.w = 1.0
        path.poses.append(ps)
    return path


def obstacles(rng):
    msg = MarkerArray()
    for i in range(int(rng.choice([0, 1, 2, 12]))):
        m = Marker(
            header=Header(frame_id='world' if rng.random() < 0.95 else 'camera'), ns='fuzz', id=i
        )
        m.type = Marker.SPHERE if rng.random() < 0.9 else Marker.CUBE
        m.action = (
            Marker.ADD
            if rng.random() < 0.9
            else int(rng.choice([Marker.DELETE, Marker.DELETEALL]))
        )
        m.pose.position.x, m.pose.position.y, m.pose.position.z = vector(
            rng, (0.5, 0.0, 0.15), 0.2
        )
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = number(rng, rng.uniform(0.01, 0.1))
        msg.markers.append(m)
    return msg


def model_file(rng, trusted, parts, k):
    """
    Return a path to announce: a valid model, a corrupted copy, a truncated one.

    Or one outside the directory.
    """
    choice = rng.integers(7)
    if choice == 0:
        return trusted / str(rng.choice(['a.npz', 'b.npz']))
    if choice == 1:  # random bytes flipped
        data = bytearray((trusted / 'a.npz').read_bytes())
        for i in rng.integers(0, len(data), 20):
            data[i] = int(rng.integers(256))
        (trusted / f'flip_{k}.npz').write_bytes(bytes(data))
        return trusted / f'flip_{k}.npz'
    if choice == 2:
        data = (trusted / 'a.npz').read_bytes()
        (trusted / f'cut_{k}.npz').write_bytes(data[: int(rng.integers(len(data)))])
        return trusted / f'cut_{k}.npz'
    if choice == 3:  # one field made non-finite or out of range
        name = str(rng.choice(['mean_w', 'cov_w', 'noise_var', 'mixture_weights']))
        value = parts[name].copy()
        value.flat[int(rng.integers(value.size))] = float(rng.choice(SPECIAL))
        return write(trusted / f'field_{k}.npz', parts, **{name: value})
    if choice == 4:
        return write(trusted / f'meta_{k}.npz', parts, meta_duration_s=float(rng.choice(SPECIAL)))
    if choice == 5:
        return trusted / '..' / 'elsewhere.npz'
    return trusted / 'missing.npz'


def finite_outputs(paths, arrays, markers, plans):
    for p in list(paths) + list(plans):
        stamps, positions, quats = path_to_arrays(p)
        assert np.all(np.isfinite(positions)) and np.all(np.isfinite(quats))
        assert stamp_to_ns(p.header.stamp) >= 0 and (
            len(stamps) < 2 or np.all(np.diff(stamps) > 0)
        )
        assert np.all(stamps >= stamp_to_ns(p.header.stamp))
    for a in arrays:
        assert np.all(
            np.isfinite(
                [[q.position.x, q.position.y, q.position.z, q.orientation.w] for q in a.poses]
            )
        )
    for m in markers:
        values = [
            [
                k.pose.position.x,
                k.pose.position.y,
                k.pose.position.z,
                k.scale.x,
                k.scale.y,
                k.scale.z,
                k.pose.orientation.w,
            ]
            for k in m.markers
        ]
        assert np.all(np.isfinite(values))


def test_random_input_never_yields_a_non_finite_output_and_never_kills_the_node(
    launch, node, trusted
):
    with np.load(trusted / 'a.npz') as z:
        parts = {k: z[k] for k in z.files}
    remaps = [
        '-r',
        f'__node:={NAME}',
        *(a for o, t in TOPICS.items() for a in ('-p', f'pose_topics.{o}:={t}')),
        '-p', f'observed_topic:={GRIPPER_TOPIC}',
    ]
    with launch(predictor_args(trusted / 'a.npz', MODEL_TOPIC, *remaps)) as proc:
        pubs = {o: node.create_publisher(PoseStamped, t, 10) for o, t in TOPICS.items()}
        hand = node.create_publisher(PoseStamped, GRIPPER_TOPIC, 10)
        via = node.create_publisher(Path, f'/{NAME}/via_points', 10)
        obstacle = node.create_publisher(MarkerArray, f'/{NAME}/obstacles', 10)
        announce = node.create_publisher(String, MODEL_TOPIC, LATCHED)
        paths = Collector(node, Path, f'/{NAME}/path', latched_reader())
        arrays = Collector(node, PoseArray, f'/{NAME}/poses', latched_reader())
        markers = Collector(node, MarkerArray, f'/{NAME}/uncertainty', latched_reader())
        clearances = Collector(node, MarkerArray, f'/{NAME}/obstacle_markers',
                               latched_reader())
        progress = Collector(node, Float64MultiArray, f'/{NAME}/progress', latched_reader())
        client = node.create_client(
            GetPlan, f'/{NAME}/condition', qos_profile=QoSProfile(depth=100)
        )
        for pub in (*pubs.values(), hand, via, obstacle, announce):
            wait_matched(node, pub)
        assert client.wait_for_service(timeout_sec=10.0)

        rng = np.random.default_rng(12)
        stamp, futures, counts = 1_700_000_000 * 10**9, [], {}
        for k in range(1, FUZZ_INPUTS + 1):
            stamp += 5_000_000
            action = str(rng.choice(['pose'] * 12 + ['gripper'] * 4
                                    + ['via', 'obstacles', 'model', 'condition']))
            counts[action] = counts.get(action, 0) + 1
            if action == 'pose':
                pubs[str(rng.choice(OBJECTS))].publish(pose(rng, stamp))
            elif action == 'gripper':
                hand.publish(gripper(rng, stamp, counts[action]))
            elif action == 'via':
                via.publish(via_path(rng, 3.0))
            elif action == 'obstacles':
                obstacle.publish(obstacles(rng))
            elif action == 'model':
                announce.publish(String(data=str(model_file(rng, trusted, parts, k))))
            else:
                request = GetPlan.Request(tolerance=number(rng, 0.005))
                request.goal = pose(rng, int(rng.uniform(0, 3.0) * 1e9))
                futures.append(client.call_async(request))
            spin_for(node, 0.01)
        spin_until(
            node, lambda: all(f.done() for f in futures), 30.0, 'answers to every ~/condition call'
        )
        plans = [f.result().plan for f in futures]
        assert min(counts.values()) >= 10 and len(paths.messages) >= 20, (
            counts,
            len(paths.messages),
        )
        finite_outputs(
            paths.messages, arrays.messages, markers.messages + clearances.messages, plans
        )
        # the sweep was followed now and then (objects moving end it) and its progress is finite
        followed = [m.data for m in progress.messages if len(m.data)]
        assert len(followed) >= 3 and np.all(np.isfinite(np.concatenate(followed)))

        # Still serving: the valid model, no via-points, no obstacles, a clean scene.
        mark = proc.mark()
        announce.publish(String(data=str(trusted / 'a.npz')))
        proc.wait_for(
            rf'{MODEL_TOPIC}: (loaded model .*a.npz|.*a.npz is the model already loaded)',
            since=mark,
        )
        via.publish(Path())
        obstacle.publish(MarkerArray())
        proc.wait_for(r'~/via_points: 0 via-point', since=mark)
        proc.wait_for(r'~/obstacles: 0 obstacle', since=mark)
        spin_for(node, POSE_TIMEOUT + 0.2)  # the gripper silent: no motion followed any more
        s = scene(3)
        stamp += 10**9
        for o in OBJECTS:
            stamp += 1_000_000
            pubs[o].publish(pose_stamped_msg(s[o].b, s[o].quaternion, 'world', stamp))
        spin_until(
            node,
            lambda: any(stamp_to_ns(p.header.stamp) == stamp for p in paths.messages),
            10.0,
            "the clean scene's Path",
        )
        got = next(p for p in paths.messages if stamp_to_ns(p.header.stamp) == stamp)
        expected = fit(31)
        assert_path_is_prediction(got, expected.predict(s, PHASES)[0], stamp, expected.duration)
        assert_no_crash(proc)
        node.destroy_client(client)
