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
predictor_node as a real process.

Object poses in, the core's prediction out as Path / PoseArray / MarkerArray.

One predictor serves the module (each test moves the objects to a scene of
its own); the reload test starts its own.
"""

from geometry_msgs.msg import PoseArray, PoseStamped
from msg_adapters.arrays import ellipsoids, path_to_arrays, stamp_to_ns
from msg_adapters.bags import START_NS
from msg_adapters.cdr import ENCAPSULATION
from msg_adapters.ros import pose_stamped_msg
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from std_msgs.msg import String
from std_srvs.srv import Trigger
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.demos import ViaPoint
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.synthetic import pick_and_place, pick_and_place_scene
from tp_promp_ros.datasets.synthetic_tasks import pouring_scene, pouring_with_truth
from tp_promp_ros.nodes.common import LATCHED, Throttle
from tp_promp_ros.testing.client import (call, Collector, latched_reader, ServiceCaller,
                                         spin_for, spin_until, wait_matched)
from visualization_msgs.msg import Marker, MarkerArray

TOPICS = {'object_a': '/object_a/pose', 'object_b': '/object_b/pose'}
N_POINTS = 41  # phase 0.5 is sample 20
PHASES = np.linspace(0, 1, N_POINTS)
POSE_TIMEOUT = 0.6
MAX_RATE = 20.0
VIA_STD = 0.005
QUIET = 0.4  # seconds of silence that show no (wrong) output follows


def predictor_args(model_path, model_topic, *extra):
    return [
        '-m',
        'tp_promp_ros.nodes.predictor_node',
        '--ros-args',
        '-p',
        f'model_path:={model_path}',
        '-p',
        f'model_topic:={model_topic}',
        '-p',
        f'pose_timeout:={POSE_TIMEOUT}',
        '-p',
        f'max_rate:={MAX_RATE}',
        '-p',
        f'n_points:={N_POINTS}',
        '-p',
        'n_ellipsoids:=5',
        '-p',
        f'via_point_std:={VIA_STD}',
        *extra,
    ]


def fit(seed, learner='em'):
    return TPProMP.fit(pick_and_place(6, seed=seed), basis=Basis(n_rbf=8), learner=learner)


def scene(seed):
    return pick_and_place_scene(np.random.default_rng(seed), 'any')


def shifted(s, frame, dx):
    return {**s, frame: RigidTransform(s[frame].A, s[frame].b + np.asarray(dx))}


class Rig:
    """Publishers of the object poses and collectors of the predictor's outputs, all matched."""

    def __init__(self, node, name='predictor_node', topics=TOPICS):
        self.node, self.name = node, name
        self.pubs = {f: node.create_publisher(PoseStamped, t, 10) for f, t in topics.items()}
        self.via = node.create_publisher(Path, f'/{name}/via_points', 10)
        self.paths = Collector(node, Path, f'/{name}/path', latched_reader())
        self.arrays = Collector(node, PoseArray, f'/{name}/poses', latched_reader())
        self.markers = Collector(node, MarkerArray, f'/{name}/uncertainty', latched_reader())
        wait_matched(node, self.via)
        for c in (self.paths, self.arrays, self.markers):
            c.wait_publisher()
        self.stamp = START_NS

    def clear(self):
        """Forget every output received so far."""
        for c in (self.paths, self.arrays, self.markers):
            c.clear()

    def match_poses(self):
        """Wait for the predictor's pose subscriptions (they exist once it has a model)."""
        for pub in self.pubs.values():
            wait_matched(self.node, pub)
        return self

    def publish(self, poses, frame_id='world', only=None):
        """
        Publish the scene's poses (each a new, later stamp.

        Only the frames in ``only`` if given); the last stamp.

        The prediction for the new scene carries the last stamp when the last
        frame published is one that moved (or when every frame is new).
        """
        for f, T in poses.items():
            if only is None or f in only:
                self.stamp += 1_000_000
                self.pubs[f].publish(pose_stamped_msg(T.b, T.quaternion, frame_id, self.stamp))
        return self.stamp

    def path_stamped(self, stamp, timeout=5.0):
        """
        Return the Path whose header stamp (= newest pose stamp) is ``stamp``.

        Once its PoseArray and markers came too.
        """

        def stamped(c):
            return [
                m
                for m in c.messages
                if stamp_to_ns((m.markers[0] if c is self.markers else m).header.stamp) == stamp
            ]

        spin_until(
            self.node,
            lambda: all(stamped(c) for c in (self.paths, self.arrays, self.markers)),
            timeout,
            f'a prediction stamped {stamp}',
        )
        return stamped(self.paths)[0]

    def silent(self, seconds=QUIET):
        """No prediction of any kind arrives for ``seconds``."""
        counts = [len(c.messages) for c in (self.paths, self.arrays, self.markers)]
        spin_for(self.node, seconds)
        return counts == [len(c.messages) for c in (self.paths, self.arrays, self.markers)]


@pytest.fixture(scope='module')
def model_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('model') / 'model.npz'
    save_model(fit(31), path)
    return path


def predictor_fixture(model_topic):
    """Return a module-scoped fixture: a predictor_node process serving ``model_file``."""

    @pytest.fixture(scope='module')
    def predictor(launch, model_file):
        with launch(predictor_args(model_file, model_topic)) as proc:
            yield proc
            assert_no_crash(proc)

    return predictor


predictor = predictor_fixture('/predictor_test/model')


def assert_no_crash(proc):
    """Alive, and nothing went wrong unexpectedly (the callback guard would have logged it)."""
    assert proc.alive()
    assert not proc.lines_matching(r'Traceback| failed, ignored: '), proc.output


@pytest.fixture(scope='module')
def rig(predictor, module_node):
    return Rig(module_node).match_poses()


def assert_path_is_prediction(path, mean, start_ns, duration):
    stamps, positions, quats = path_to_arrays(path)
    assert path.header.frame_id == 'world' and stamp_to_ns(path.header.stamp) == start_ns
    assert np.abs(positions - mean[:, :3]).max() < 1e-6
    assert np.array_equal(stamps, start_ns + np.rint(PHASES * duration * 1e9).astype(np.int64))
    assert np.allclose(quats, [0, 0, 0, 1])


def test_path_poses_and_uncertainty_equal_the_core_prediction(rig, model, predictor):
    s = scene(1)
    stamp = rig.publish(s)
    path = rig.path_stamped(stamp)
    mean, cov = model.predict(s, PHASES)
    assert_path_is_prediction(path, mean, stamp, model.duration)

    array = next(a for a in rig.arrays.messages if stamp_to_ns(a.header.stamp) == stamp)
    xyz = np.array([[p.position.x, p.position.y, p.position.z] for p in array.poses])
    assert np.abs(xyz - mean).max() < 1e-6
    markers = next(
        m for m in rig.markers.messages if stamp_to_ns(m.markers[0].header.stamp) == stamp
    ).markers
    assert markers[0].action == Marker.DELETEALL and len(markers) == 6
    picks = [0, 10, 20, 30, 40]
    diameters, _ = ellipsoids(cov[picks])
    assert np.allclose(
        [[m.scale.x, m.scale.y, m.scale.z] for m in markers[1:]], diameters, rtol=1e-6
    )
    assert np.allclose(
        [[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in markers[1:]],
        mean[picks],
        atol=1e-6,
    )


def test_republishes_only_when_an_object_moves(rig, model):
    s = scene(2)
    rig.path_stamped(rig.publish(s))
    rig.publish(shifted(s, 'object_a', [0.0004, 0, 0]))  # below min_motion (1 mm): nothing new
    assert rig.silent()
    moved = shifted(s, 'object_b', [0, 0.02, 0])
    stamp = rig.publish(moved)
    assert_path_is_prediction(
        rig.path_stamped(stamp), model.predict(moved, PHASES)[0], stamp, model.duration
    )


def test_rate_limit_holds_back_changes_and_publishes_the_latest(rig, model):
    s = scene(3)
    rig.path_stamped(rig.publish(s))
    rig.paths.clear()
    t0 = rig.node.get_clock().now()
    for k in range(30):  # 30 moves at ~100 Hz, limit 20 Hz
        last = shifted(s, 'object_a', [0.005 * (k + 1), 0, 0])
        # object_b kept current: on a loaded machine the loop can outlast pose_timeout
        rig.publish(last, only={'object_b'})
        stamp = rig.publish(last, only={'object_a'})
        spin_for(rig.node, 0.01)
    final = rig.path_stamped(stamp)
    elapsed = (rig.node.get_clock().now() - t0).nanoseconds / 1e9
    assert len(rig.paths.messages) <= elapsed * MAX_RATE + 2
    assert len(rig.paths.messages) < 30
    assert_path_is_prediction(final, model.predict(last, PHASES)[0], stamp, model.duration)


def _via_path(points, frame='world'):
    path = Path()
    path.header.frame_id = frame
    path.poses = [pose_stamped_msg(p, (0, 0, 0, 1), frame, t_ns) for t_ns, p in points]
    return path


def send_mid_via_point(rig, model, seed, rise):
    """
    Serve scene(seed), then send one via-point ``rise`` m above its prediction at half the ...

    ... duration.

    Returns (scene, its stamp, the via-point's time ns, its position); the
    collectors are cleared just before the via-point goes out.
    """
    s = scene(seed)
    stamp = rig.publish(s)
    plain = model.predict(s, PHASES)[0]
    rig.path_stamped(stamp)
    t_ns = int(round(model.duration / 2 * 1e9))
    target = plain[20] + [0.0, 0.0, rise]
    rig.clear()
    rig.via.publish(_via_path([(t_ns, target)]))
    return s, stamp, t_ns, target


def test_via_points_condition_every_streamed_prediction(rig, model, predictor):
    s, stamp, t_ns, target = send_mid_via_point(rig, model, 4, 0.04)
    conditioned = rig.paths.wait(1)
    expected = model.condition(
        s, [ViaPoint(t_ns / 1e9 / model.duration, target, std=VIA_STD)]
    ).predict(s, PHASES)[0]
    assert_path_is_prediction(conditioned, expected, stamp, model.duration)
    assert (
        np.linalg.norm(path_to_arrays(conditioned)[1][20] - target) < 0.005
    )  # through the via-point

    moved = shifted(s, 'object_b', [0.03, 0, 0])  # it conditions the next scene too
    stamp = rig.publish(moved)
    expected = model.condition(moved, [ViaPoint(t_ns / 1e9 / model.duration, target, std=VIA_STD)])
    assert_path_is_prediction(
        rig.path_stamped(stamp), expected.predict(moved, PHASES)[0], stamp, model.duration
    )

    mark = predictor.mark()
    rig.paths.clear()
    rig.via.publish(_via_path([(t_ns, target)], frame='camera'))  # rejected, the old ones stay
    predictor.wait_for(
        r"~/via_points rejected, keeping the previous 1: via-point 0: frame_id 'camera'",
        since=mark,
    )
    rig.via.publish(_via_path([(int(100e9), target)]))
    predictor.wait_for(
        r'~/via_points rejected.*time 100 s lies outside the trajectory', since=mark
    )
    assert rig.silent()

    mark = predictor.mark()
    rig.via.publish(Path())  # an empty Path clears them
    predictor.wait_for(r'~/via_points: 0 via-point\(s\)', since=mark)
    # the next scene's prediction is its own (a new scene: the poses of the last one can have
    # gone stale, pose_timeout 0.6 s, while the rejections were waited for)
    again = shifted(moved, 'object_b', [0.03, 0, 0])
    stamp = rig.publish(again)
    assert_path_is_prediction(
        rig.path_stamped(stamp), model.predict(again, PHASES)[0], stamp, model.duration
    )


def _goal_request(start=None, goal=None, tolerance=0.0):
    req = GetPlan.Request()
    for ps, spec in ((req.start, start), (req.goal, goal)):
        if spec is not None:
            frame, t_ns, p = spec
            ps.header.frame_id = frame
            ps.header.stamp.sec, ps.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
            ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(v) for v in p)
    req.tolerance = tolerance
    return req


def test_condition_service_plans_through_start_and_goal(rig, model, predictor):
    # the client discovered first: the poses must not go stale (pose_timeout 0.6 s) meanwhile
    with ServiceCaller(rig.node, GetPlan, '/predictor_node/condition') as condition:
        s = scene(5)
        stamp = rig.publish(s)
        rig.path_stamped(stamp)
        plain = model.predict(s, PHASES)[0]
        p_start, p_goal = plain[0] + [0.02, 0, 0], plain[-1] + [0, -0.03, 0.02]
        plan = condition(
            _goal_request(('world', 0, p_start), ('world', 0, p_goal), tolerance=0.002),
            idempotent=True,
        ).plan
        # only the start, 1 s into the motion, with the default std; the unset goal is ignored
        p_mid = plain[10] + [0, 0, 0.03]
        mid = condition(_goal_request(('world', 1_000_000_000, p_mid)), idempotent=True).plan
    expected = model.condition(
        s, [ViaPoint(0.0, p_start, std=0.002), ViaPoint(1.0, p_goal, std=0.002)]
    )
    assert_path_is_prediction(plan, expected.predict(s, PHASES)[0], stamp, model.duration)
    _, positions, _ = path_to_arrays(plan)
    # the 2 mm tolerance pulls both ends most of the way from the plain prediction to the requested
    # points
    # (how far depends on the model's own spread there: a compromise, not an exact pin)
    assert np.linalg.norm(positions[0] - p_start) < 0.3 * np.linalg.norm(p_start - plain[0])
    assert np.linalg.norm(positions[-1] - p_goal) < 0.3 * np.linalg.norm(p_goal - plain[-1])

    expected = model.condition(s, [ViaPoint(1.0 / model.duration, p_mid, std=VIA_STD)])
    assert_path_is_prediction(mid, expected.predict(s, PHASES)[0], stamp, model.duration)


@pytest.mark.parametrize(
    'seed, request_spec, reason',
    [
        (
            60,
            {'start': ('camera', 0, [0, 0, 0])},
            "start frame_id 'camera' is not the object poses' frame 'world'",
        ),
        (
            61,
            {'goal': ('world', 100_000_000_000, [0, 0, 0])},
            r'goal: time 100 s lies outside the trajectory \[0, ',
        ),
        (62, {'goal': ('world', 0, [np.nan, 0, 0])}, 'goal: position is not finite'),
        (
            63,
            {'goal': ('world', 0, [0, 0, 0]), 'tolerance': -1.0},
            'tolerance must be a std >= 0 in metres, got -1',
        ),
    ],
)
def test_condition_failures_give_an_empty_plan_and_say_why(
    rig, predictor, seed, request_spec, reason
):
    with ServiceCaller(rig.node, GetPlan, '/predictor_node/condition') as condition:
        rig.path_stamped(rig.publish(scene(seed)))  # fresh poses: the failure is the request's
        mark = predictor.mark()
        plan = condition(_goal_request(**request_spec)).plan
    assert plan.poses == [] and plan.header.frame_id == 'world'
    predictor.wait_for(r'~/condition failed, returning an empty plan: ' + reason, since=mark)
    assert predictor.alive()


def test_bad_poses_are_ignored_with_a_warning_and_no_wrong_path(rig, model, predictor):
    s = scene(7)
    rig.path_stamped(rig.publish(s))
    mark = predictor.mark()

    rig.stamp += 1_000_000
    rig.pubs['object_a'].publish(
        pose_stamped_msg([np.nan, 0.5, 0.0], [0, 0, 0, 1], 'world', rig.stamp)
    )
    predictor.wait_for(r'object_a: pose is not finite .*; ignored', since=mark)
    # The poses are read from the serialized message: a truncated one is named, not a crash.
    rig.pubs['object_a'].publish(ENCAPSULATION + bytes(8))
    predictor.wait_for(r'object_a: serialized PoseStamped truncated \(12 bytes\); ignored',
                       since=mark)
    rig.publish(shifted(s, 'object_b', [0.05, 0, 0]), frame_id='camera', only={'object_b'})
    predictor.wait_for(
        r"object_b: pose in frame 'camera', expected fixed_frame 'world'; ignored", since=mark
    )
    assert rig.silent()

    # object_b goes stale; and a stale-pose line of an earlier test on this node is more than
    # the throttle's period old, so this one is printed
    spin_for(rig.node, max(POSE_TIMEOUT + 0.1, Throttle(None).period + 0.1))
    rig.publish(shifted(s, 'object_a', [0.05, 0, 0]), only={'object_a'})
    predictor.wait_for(
        r'not predicting: stale pose \(object_b \d\.\d\d s old; pose_timeout 0.6 s\)', since=mark
    )
    assert rig.silent()
    plan = call(
        rig.node,
        GetPlan,
        '/predictor_node/condition',
        _goal_request(goal=('world', 0, [0.5, 0, 0.1])),
    ).plan
    assert plan.poses == []
    predictor.wait_for(r'~/condition failed, returning an empty plan: stale pose', since=mark)

    back = shifted(s, 'object_a', [0.05, 0, 0])  # fresh poses again: served as before
    stamp = rig.publish(back)
    assert_path_is_prediction(
        rig.path_stamped(stamp), model.predict(back, PHASES)[0], stamp, model.duration
    )
    assert predictor.alive()


def test_reload_keeps_the_old_model_on_failure_and_follows_the_learner_topic(
    tmp_path, launch, node
):
    model_file = tmp_path / 'model.npz'
    model_file.write_bytes(b'PK\x03\x04 truncated')
    topic = '/reload_test/model'
    # Its own node name and pose topics: the module's predictor is still running.
    topics = {f: f'/reload_test/{f}/pose' for f in TOPICS}
    remaps = [
        '-r',
        '__node:=reload_predictor',
        *(a for f, t in topics.items() for a in ('-p', f'pose_topics.{f}:={t}')),
    ]
    with launch(predictor_args(model_file, topic, *remaps)) as proc:
        assert 'no model' in proc.lines_matching('^READY')[0]
        assert proc.lines_matching(
            r'model load failed, no model loaded: .*model.npz: not a readable tp_promp_ros '
            r'model file'
        )
        r = Rig(node, 'reload_predictor', topics)
        s = scene(8)
        assert (
            r.pubs['object_a'].get_subscription_count() == 0
        )  # no model, no frames to listen to yet
        assert r.silent()
        plan = call(
            node,
            GetPlan,
            '/reload_predictor/condition',
            _goal_request(goal=('world', 0, [0.5, 0, 0.1])),
        ).plan
        assert plan.poses == []
        proc.wait_for(r'~/condition failed, returning an empty plan: no model loaded')

        first = fit(41)
        save_model(first, model_file)
        reply = call(node, Trigger, '/reload_predictor/reload', Trigger.Request(), idempotent=True)
        assert reply.success and 'loaded model' in reply.message
        stamp = r.match_poses().publish(s)
        assert_path_is_prediction(
            r.path_stamped(stamp), first.predict(s, PHASES)[0], stamp, first.duration
        )

        model_file.write_bytes(
            model_file.read_bytes()[:300]
        )  # truncated: reload fails, old model stays
        reply = call(node, Trigger, '/reload_predictor/reload', Trigger.Request(), idempotent=True)
        assert not reply.success and 'keeping the current model' in reply.message
        moved = shifted(s, 'object_a', [0.02, 0, 0])
        stamp = r.publish(moved, only={'object_a'})
        assert_path_is_prediction(
            r.path_stamped(stamp), first.predict(moved, PHASES)[0], stamp, first.duration
        )

        second = fit(42, learner='ridge')  # the learner announces a new file
        save_model(second, tmp_path / 'second.npz')
        announce = node.create_publisher(String, topic, LATCHED)
        mark = proc.mark()
        announce.publish(String(data=str(tmp_path / 'second.npz')))
        proc.wait_for(rf'{topic}: loaded model .*second.npz', since=mark)
        stamp = r.publish(shifted(moved, 'object_b', [0.02, 0, 0]))
        expected = second.predict(shifted(moved, 'object_b', [0.02, 0, 0]), PHASES)[0]
        assert_path_is_prediction(r.path_stamped(stamp), expected, stamp, second.duration)

        announce.publish(
            String(data=str(tmp_path / 'second.npz'))
        )  # announced again, unchanged: not reloaded
        proc.wait_for(rf'{topic}: .*second.npz is the model already loaded', since=mark)

        announce.publish(String(data=str(tmp_path / 'missing.npz')))
        proc.wait_for(
            rf'{topic}: model load failed, keeping the current model: '
            r'.*missing.npz: no such model file',
            since=mark,
        )
        reply = call(node, Trigger, '/reload_predictor/reload', Trigger.Request(),
                     idempotent=True)  # model_path followed the topic
        assert reply.success and 'second.npz' in reply.message
        assert_no_crash(proc)


def test_multimodal_7d_model_paths_carry_orientation_and_markers_show_each_mode(
    tmp_path, launch, node
):
    """Pouring (pitcher left or right of the cup): a 2-component 7-D mixture."""
    demos = [sd.demo for sd in pouring_with_truth(6, seed=1)]
    model = TPProMP.fit(demos, basis=Basis(n_rbf=3), n_components=2)
    save_model(model, tmp_path / 'pour.npz')
    topics = {o: f'/pour_test/{o}/pose' for o in model.object_names}
    remaps = [
        '-r',
        '__node:=pour_predictor',
        '-p',
        'n_ellipsoids:=4',
        *(a for o, t in topics.items() for a in ('-p', f'pose_topics.{o}:={t}')),
    ]
    with launch(predictor_args(tmp_path / 'pour.npz', '/pour_test/model', *remaps)) as proc:
        assert 'objects=pitcher,cup' in proc.lines_matching('^READY')[0]
        r = Rig(node, 'pour_predictor', topics).match_poses()
        s = pouring_scene(np.random.default_rng(5))
        stamp = r.publish(s)
        path = r.path_stamped(stamp)
        modes = model.predict_modes(s, PHASES)
        assert len(modes) == 2 and modes[0].weight >= modes[1].weight
        _, positions, quats = path_to_arrays(path)
        assert np.abs(positions - modes[0].mean[:, :3]).max() < 1e-6
        assert (
            np.abs(quats - modes[0].mean[:, 3:]).max() < 1e-6
        )  # the model's orientation, not a fixed one
        assert np.allclose(np.linalg.norm(quats, axis=1), 1.0)
        markers = next(
            m for m in r.markers.messages if stamp_to_ns(m.markers[0].header.stamp) == stamp
        ).markers[1:]
        assert len(markers) == 8 and len({(m.color.r, m.color.g, m.color.b) for m in markers}) == 2
        picks = [0, 13, 27, 40]
        for mode, group in zip(modes, (markers[:4], markers[4:])):
            assert np.allclose(
                [[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in group],
                mode.mean[picks, :3],
                atol=1e-6,
            )
        assert_no_crash(proc)
