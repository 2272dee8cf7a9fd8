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
predictor_node: object poses in, the TP-ProMP trajectory for that scene out.

Subscribes one geometry_msgs/PoseStamped topic per object of the model
(``pose_topics.<object>``, default ``/<object>/pose``; the model's task frames,
paired-object frames included, are built from these poses).  When every
object has a valid pose received less than ``pose_timeout`` seconds ago (on
the node clock, so ``use_sim_time`` and a replayed /clock apply), all
in ``fixed_frame``, it predicts and publishes (latched, so a late subscriber
gets the current plan):

- ``~/path``        nav_msgs/Path, pose k stamped start + phase_k * duration, where
                    start is the newest object-pose stamp;
- ``~/poses``       geometry_msgs/PoseArray, the same poses;
- ``~/uncertainty`` visualization_msgs/MarkerArray, 2-sigma position ellipsoids, one
                    colour per mode of a multi-modal (mixture) model.

Path and PoseArray follow the most probable mode (after via-point
re-weighting and obstacle-aware mode choice).

Obstacles: ``~/obstacles`` (``obstacles_type`` 'markers': visualization_msgs/
MarkerArray of SPHERE markers, radius half the largest scale; 'poses':
geometry_msgs/PoseArray, every pose a sphere of ``obstacle_radius`` m; in
``fixed_frame``) replaces the current obstacle set; an empty message clears
it.  Every prediction (streamed and ``~/condition``) is then steered clear
of them by :func:`tp_promp_ros.core.obstacles.avoid_obstacles` (mean
clearance >= ``obstacle_margin`` m, per-phase collision probability <=
``collision_level``, weight move <= ``max_sigma`` learned standard
deviations, the best mode chosen), and ``~/obstacle_markers``
(MarkerArray, latched) shows the spheres and the clearance of the published
mean (green >= margin, red short).  When no mode can avoid them within the
learned variability the node publishes an empty Path and PoseArray (never a
colliding plan) and logs why.  A bad obstacle message is logged and ignored
(the previous obstacles stay).

It republishes only when an object moved more than ``min_motion`` metres or
``min_rotation`` radians (or the model or via-points changed), at most
``max_rate`` times a second; a change held back by the rate limit is
published (from the poses current then) as soon as the limit allows.
The node clock may jump back (a replay restarting, ``bag_replay --loop``, a
simulator reset): the jump is logged once, and pose ages and the rate limit
restart from the new time, so output never stalls.
Stale, wrong-frame or NaN poses are warned about (throttled) and never
produce a path.

Also: ``~/via_points`` (nav_msgs/Path, persistent via-points conditioning every
prediction, stamps by the time rule of :mod:`tp_promp_ros.nodes.inputs`; an
empty Path clears them), ``~/condition`` (nav_msgs/srv/GetPlan,
start/goal as via-points, see :meth:`PredictorNode._on_condition`),
``~/reload`` (std_srvs/Trigger) and the learner's latched model topic
(``model_topic``, std_msgs/String with the model path).  Via-points constrain
positions only (their orientation is not used), with an isotropic std in metres.

Trust and bounded work.  Models are loaded only from ``model_dir`` (default:
the directory of ``model_path``, refused at start when every user may write
there), only regular files (no FIFO, device, or
symlink out of the directory), and only after the file passed the core's
validation and a full prediction with the new model came out finite; else
the previous model stays and an ERROR says why.  A new via-point or obstacle
set likewise becomes current only after a prediction with it succeeded.
Every output (Path, PoseArray, markers, ~/condition plan) is checked finite,
with stamps a builtin_interfaces/Time can hold, before anything of it is
published.  At most ``max_via_points`` via-points and ``max_obstacles``
obstacles per message are accepted (both read-only); n_points, the model's
weights and max_via_points must fit the prediction budget of
:func:`tp_promp_ros.nodes.parameters.over_budget` (else the setting or the
model is refused with the reason; at start-up the node exits with status 2);
``~/condition`` queues up to
``condition_queue_depth`` requests.  Every logged line passes through
:func:`msg_adapters.logtext.printable`.
"""

from dataclasses import dataclass, replace
from functools import partial
import os
import sys
from typing import Dict, List, Optional, Sequence, Tuple

from geometry_msgs.msg import PoseArray, PoseStamped
from msg_adapters.arrays import check_stamps, checked_transform, MessageError
from msg_adapters.bags import default_pose_topic
from msg_adapters.cdr import pose_stamped_from_cdr, prediction_cdr, unit_quaternion
from msg_adapters.ros import (mode_ellipsoids, obstacle_markers_cdr, path_msg, time_msg,
                              uncertainty_markers_cdr)
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header, String
from std_srvs.srv import Trigger
from tp_promp_ros.core.demos import check_position, MAX_DURATION_S, ViaPoint
from tp_promp_ros.core.errors import ModelFileError, TPProMPError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.model_file import load_model, trusted_path
from tp_promp_ros.core.obstacles import (avoid_obstacles, AvoidanceConfig, clearance,
                                         InfeasibleObstacleError)
from tp_promp_ros.core.tppromp import TPProMP
from visualization_msgs.msg import MarkerArray

from .common import (ConfigError, declare, LATCHED, PrintableLogger, report, run, service_qos,
                     stream_qos, Throttle)
from .inputs import (as_via_points, end_via_point, float32_std, moved, ObjectPose,
                     obstacle_set, outside_variability, probe_scene, timed_points,
                     VARIABILITY_SIGMA)
from .model_source import trust_root
from .pacing import ClockWatch, RateLimit
from .parameters import first_reason, over_budget, PREDICTOR, Spec

#: The parameters applied at once when set at runtime (the rest are read-only or read on use).
TUNABLE = (
    'pose_timeout',
    'min_motion',
    'min_rotation',
    'max_rate',
    'n_points',
    'n_ellipsoids',
    'via_point_std',
    'default_orientation',
    'obstacle_radius',
)
AVOIDANCE = {'obstacle_margin': 'margin', 'collision_level': 'level', 'max_sigma': 'max_sigma'}


class NotReady(TPProMPError):
    """No prediction possible right now (no model, missing or stale poses); the text says which."""


class Waiting(NotReady):
    """Nothing to predict from yet (no model, or an object without a pose): logged as info."""


class OverBudget(ModelFileError):
    """A model whose predictions with the current settings would exceed the work budget."""


def file_signature(path: str) -> Optional[Tuple[str, int, int, int]]:
    """
    Return (real path, inode, mtime ns, size) of a file, or None if there is none.

    It tells a rewritten model file apart.
    """
    try:
        st = os.stat(path)
    except OSError:
        return None
    return os.path.realpath(path), st.st_ino, st.st_mtime_ns, st.st_size


def weights(model: TPProMP) -> int:
    """Return the number of weights a prediction of ``model`` works on (every mode's)."""
    return sum(c.n_weights for c in model.components)


@dataclass(frozen=True)
class Outputs:
    """
    A prediction ready to publish, every part built and checked finite.

    Serialized Path and PoseArray, each mode's ellipsoids, and per obstacle
    the nearest point of the mean (O, 3) and its clearance (O,), metres.
    """

    path: bytes
    poses: bytes
    ellipsoids: list
    nearest: np.ndarray
    clearances: np.ndarray


class PredictorNode(Node):

    def __init__(self):
        super().__init__('predictor_node')
        self.log = PrintableLogger(self.get_logger())  # every line: outside text is escaped
        values = {name: declare(self, name, spec) for name, spec in PREDICTOR.items()}
        self.model_path, self.fixed_frame = values['model_path'], values['fixed_frame']
        self.model_topic, self.obstacles_type = values['model_topic'], values['obstacles_type']
        # Read-only: they bound the work of every prediction (see over_budget).
        self.max_via_points, self.max_obstacles = values['max_via_points'], values['max_obstacles']
        self.model = None
        if not self.fixed_frame:
            raise ConfigError('parameter fixed_frame is empty')
        self.settings = {}
        self.avoidance = AvoidanceConfig()
        result = self.apply(values)
        if not result.successful:
            raise ConfigError(f'parameter {result.reason}')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pose_qos = stream_qos(values['pose_qos_depth'], values['pose_qos_reliability'])
        self.model_dir, path = trust_root(values['model_dir'], self.model_path)
        if path != self.model_path:  # made absolute: ~/reload must not join it to model_dir again
            self.model_path = path
            self.set_parameters([Parameter('model_path', Parameter.Type.STRING, path)])
        self.throttle = Throttle(self.log)
        self._create_interfaces(service_qos(values['condition_queue_depth']))

        self.model_signature = None
        self.pose_subs = {}
        self.poses = {}  # object -> ObjectPose, the last valid pose of each model object
        self.via_times = []  # the persistent via-points, TimedPoints (s from the plan start)
        self.obstacles = []  # core Obstacles of the last valid ~/obstacles message
        self.obstacle_choice = (
            None  # the last obstacle mode choice logged: (chosen, feasible per mode)
        )
        self.published = None  # object -> ObjectPose of the last published prediction
        self.clock_watch = ClockWatch()
        self.rate = RateLimit()  # spaces the published predictions on the node clock
        self.held_back = None  # one-shot timer publishing a change the rate limit held back
        # The held-back timer runs on the steady clock: a node clock set back cannot strand it.
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.model_path:
            ok, message = self.load(self.model_path, at_start=True)
            report(self.log, ok, message)
        else:
            self.log.warning(
                f'no model_path; waiting for a model on {self.model_topic} or ~/reload'
            )

    def _create_interfaces(self, condition_qos):
        guard = self.throttle.guard
        self.path_pub = self.create_publisher(Path, '~/path', LATCHED)
        self.poses_pub = self.create_publisher(PoseArray, '~/poses', LATCHED)
        self.markers_pub = self.create_publisher(MarkerArray, '~/uncertainty', LATCHED)
        self.obstacle_pub = self.create_publisher(MarkerArray, '~/obstacle_markers', LATCHED)
        obstacle_msg = MarkerArray if self.obstacles_type == 'markers' else PoseArray
        self.create_subscription(obstacle_msg, '~/obstacles', guard(self._on_obstacles), 10)
        self.create_subscription(Path, '~/via_points', guard(self._on_via_points), 10)
        self.create_subscription(String, self.model_topic, guard(self._on_model_topic), LATCHED)
        self.create_service(
            GetPlan, '~/condition', guard(self._on_condition), qos_profile=condition_qos
        )
        self.create_service(Trigger, '~/reload', guard(self._on_reload))

    # -- parameters -------------------------------------------------------------------------------
    def apply(self, values: Dict[str, object]) -> SetParametersResult:
        """
        Check the parameters in ``values`` (name -> value); if all are good, apply the tunables.

        The result says why not otherwise, and nothing changes then.
        """
        reason = first_reason(PREDICTOR, values)
        settings = {**self.settings, **{n: v for n, v in values.items() if n in TUNABLE}}
        avoidance = self.avoidance
        try:
            if 'default_orientation' in values:
                settings['default_orientation'] = unit_quaternion(
                    values['default_orientation'], 'default_orientation'
                )
            changes = {AVOIDANCE[n]: v for n, v in values.items() if n in AVOIDANCE}
            if changes and not reason:
                avoidance = AvoidanceConfig(**{**vars(self.avoidance), **changes})
        except TPProMPError as exc:
            reason = reason or str(exc)
        if not reason and self.model is not None:
            reason = over_budget(settings['n_points'], weights(self.model), self.max_via_points)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        self.settings, self.avoidance = settings, avoidance
        for name, value in settings.items():
            setattr(self, name, value)
        self.phases = np.linspace(0.0, 1.0, self.n_points)
        return SetParametersResult(successful=True)

    def _on_set_parameters(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        result = self.apply({p.name: p.value for p in parameters})
        if result.successful and any(p.name in TUNABLE or p.name in AVOIDANCE for p in parameters):
            self.log.info(
                'parameters set: ' + ', '.join(f'{p.name}={p.value}' for p in parameters)
            )
            self.published = None  # the next update publishes with the new settings
            if self.model is not None:
                self.update()
        return result

    def ready_info(self):
        if self.model is None:
            return 'no model'
        return (
            f'model={self.model_path} objects={",".join(self.model.object_names)} '
            f'frames={",".join(self.model.frame_names)}'
        )

    # -- model ------------------------------------------------------------------------------------
    def load(self, path: str, at_start: bool = False) -> Tuple[bool, str]:
        """
        Load a model file from model_dir and try it: (success, message).

        On failure the current model stays.  ``at_start`` a model over the
        budget is a ConfigError (the start-up settings and model do not fit).
        """
        try:
            real = trusted_path(path, self.model_dir)
            signature = file_signature(real)
            model = load_model(real, TPProMP)
            reason = over_budget(self.n_points, weights(model), self.max_via_points)
            if reason:
                raise OverBudget(f'{real}: {reason}; set a smaller n_points or train a '
                                 'smaller model')
            try:
                self.tried(model, [], [])
            except TPProMPError as exc:
                raise ModelFileError(
                    f'{real}: a prediction with this model fails: {exc}'
                ) from None
        except (TPProMPError, OSError) as exc:
            if at_start and isinstance(exc, OverBudget):
                raise ConfigError(f'model_path {exc}') from None
            kept = 'keeping the current model' if self.model is not None else 'no model loaded'
            return False, f'model load failed, {kept}: {exc}'
        self.model, self.model_path, self.model_signature = model, path, signature
        self._subscribe_poses(model)
        self.published = None
        self.update()
        topics = {o: self.get_parameter(f'pose_topics.{o}').value for o in model.object_names}
        return True, (
            f'loaded model {path}: objects on {topics}, frames {list(model.frame_names)}, '
            f'{model.dim}-D, {model.n_components} mode(s), duration {model.duration:.3f} s'
        )

    def _subscribe_poses(self, model):
        """One pose subscription per object of ``model`` (topic parameter pose_topics.<object>)."""
        for obj in [o for o in self.pose_subs if o not in model.object_names]:
            self.destroy_subscription(self.pose_subs.pop(obj))
            self.poses.pop(obj, None)
        for obj in model.object_names:
            if obj in self.pose_subs:
                continue
            name = f'pose_topics.{obj}'
            topic = (
                self.get_parameter(name).value
                if self.has_parameter(name)
                else declare(
                    self,
                    name,
                    Spec(
                        default_pose_topic(obj),
                        '-',
                        f'PoseStamped topic of object {obj}.',
                        read_only=True,
                    ),
                )
            )
            self.pose_subs[obj] = self.create_subscription(
                PoseStamped,
                topic,
                self.throttle.guard(partial(self._on_pose, obj), f'{obj} pose'),
                self.pose_qos,
                raw=True,  # read by msg_adapters.cdr: no Python message object per pose
            )

    def _on_reload(self, request, response):
        response.success, response.message = self.load(self.get_parameter('model_path').value)
        report(self.log, response.success, f'~/reload: {response.message}')
        return response

    def _on_model_topic(self, msg):
        if self.model is not None and file_signature(msg.data) == self.model_signature:
            self.log.info(f'{self.model_topic}: {msg.data} is the model already loaded')
            return
        ok, message = self.load(msg.data)
        if ok:
            self.set_parameters([Parameter('model_path', Parameter.Type.STRING, msg.data)])
        report(self.log, ok, f'{self.model_topic}: {message}')

    # -- inputs -----------------------------------------------------------------------------------
    def now_ns(self) -> int:
        """
        Return the node clock (ROS time: the /clock topic with use_sim_time) in nanoseconds.

        A clock that went back since the last reading is logged once, and the
        poses held count as received now (their age on the old time line means
        nothing on the new one).
        """
        now = self.get_clock().now().nanoseconds
        back = self.clock_watch.back(now)
        if back:
            self.poses = {o: replace(p, received_ns=now) for o, p in self.poses.items()}
            self.log.info(
                f'node clock went back {back / 1e9:.3f} s (a replay restarting, --loop, a '
                'simulator reset): pose ages and the rate limit restart from now'
            )
        return now

    def _on_pose(self, obj, raw):
        """Take a serialized PoseStamped of ``obj``: checked, stored, and predicted from."""
        try:
            stamp_ns, frame_id, position, quaternion = pose_stamped_from_cdr(raw, obj)
        except MessageError as exc:
            self.throttle.warn(('unreadable', obj), f'{exc}; ignored')
            return
        if frame_id != self.fixed_frame:
            self.throttle.warn(
                ('frame_id', obj),
                f'{obj}: pose in frame {frame_id!r}, expected '
                f'fixed_frame {self.fixed_frame!r}; ignored',
            )
            return
        try:
            transform = checked_transform(position, quaternion, obj)
        except TPProMPError as exc:
            self.throttle.warn(('invalid', obj), f'{exc}; ignored')
            return
        try:
            # The Path is stamped from this stamp to duration later: both ends must fit a
            # builtin_interfaces/Time.
            check_stamps(
                [stamp_ns, stamp_ns + int(self.model.duration * 1e9)],
                f'{obj}: Path from this pose',
            )
        except MessageError as exc:
            self.throttle.warn(('stamp', obj), f'{exc}; ignored')
            return
        self.poses[obj] = ObjectPose.of(transform, quaternion, stamp_ns, self.now_ns())
        self.update()

    def scene(self) -> Tuple[Optional[Dict[str, RigidTransform]], Optional[int]]:
        """
        Return (object -> pose, plan start stamp ns) of the current plan.

        Before every object has a pose: (None, None).
        """
        if self.model is None or any(o not in self.poses for o in self.model.object_names):
            return None, None
        names = self.model.object_names
        return {o: self.poses[o].transform for o in names}, max(
            self.poses[o].stamp_ns for o in names
        )

    def via_points(self, duration: float) -> List[ViaPoint]:
        """Return the persistent via-points as ViaPoints of a model lasting ``duration`` s."""
        return as_via_points(self.via_times, duration, self.via_point_std)

    def warn_outside(self, what: str, poses, vias: Sequence[ViaPoint]):
        """Warn about via-points outside the learned variability (they are still used)."""
        if poses is None:
            return
        for i, distance in outside_variability(self.model, poses, vias):
            self.log.warning(
                f'{what}: via-point {i} lies {distance:.1f} learned standard deviations from the '
                f'prediction, outside the learned variability (> {VARIABILITY_SIGMA:g}); '
                'used anyway'
            )

    def _on_via_points(self, msg):
        notes = []
        poses, start_ns = self.scene()
        try:
            points = timed_points(msg, self.fixed_frame, start_ns, self.max_via_points, notes)
            # Without a model, checked against the longest model there can be (the rest once one is
            # loaded).
            vias = as_via_points(
                points, self.model.duration if self.model else MAX_DURATION_S, self.via_point_std
            )
            if self.model is not None:
                self.tried(self.model, vias, self.obstacles)
        except TPProMPError as exc:
            kept = len(self.via_times)
            self.log.error(f'~/via_points rejected, keeping the previous {kept}: {exc}')
            return
        for note in notes:
            self.log.info(f'~/via_points: {note}')
        if self.model is not None:
            self.warn_outside('~/via_points', poses, vias)
        self.via_times = points
        self.log.info(f'~/via_points: {len(msg.poses)} via-point(s)')
        self.published = None
        self.update()

    def _on_obstacles(self, msg):
        try:
            obstacles = obstacle_set(
                msg,
                self.obstacles_type,
                self.fixed_frame,
                self.obstacle_radius,
                self.max_obstacles,
            )
            if self.model is not None:
                self.tried(self.model, self.via_points(self.model.duration), obstacles)
        except TPProMPError as exc:
            self.log.error(
                f'~/obstacles rejected, keeping the previous {len(self.obstacles)}: {exc}'
            )
            return
        self.obstacles, self.obstacle_choice = obstacles, None
        self.log.info(f'~/obstacles: {len(obstacles)} obstacle(s)')
        self.published = None
        self.update()

    # -- prediction -------------------------------------------------------------------------------
    def current_poses(self) -> Tuple[Dict[str, RigidTransform], int]:
        """
        Return (object -> RigidTransform, newest stamp ns) for the model's objects.

        Raises NotReady saying why there is none.
        A pose is stale when the node clock (ROS time) has moved more than
        pose_timeout past its arrival.
        """
        if self.model is None:
            raise Waiting('no model loaded')
        missing = [o for o in self.model.object_names if o not in self.poses]
        if missing:
            raise Waiting(f'no pose yet for {missing}')
        now = self.now_ns()
        ages = {f: (now - p.received_ns) / 1e9 for f, p in self.poses.items()}
        stale = {f: age for f, age in ages.items() if age > self.pose_timeout}
        if stale:
            text = ', '.join(f'{f} {age:.2f} s old' for f, age in stale.items())
            raise NotReady(f'stale pose ({text}; pose_timeout {self.pose_timeout} s)')
        return self.scene()

    def predict(self, model, poses, via_points, obstacles):
        """
        Predict: (every mode, most probable first, at self.phases; the ObstacleResult or None).

        The modes are in the world frame.
        ``model`` is conditioned on the via-points if any and steered clear of
        the obstacles if any (InfeasibleObstacleError when no mode can be).
        """
        result = None
        if via_points:
            model = model.condition(poses, via_points)
        if obstacles:
            result = avoid_obstacles(model, poses, obstacles, self.avoidance)
            model = result.model
        return model.predict_modes(poses, self.phases), result

    def outputs(self, modes, duration: float, start_ns: int, obstacles) -> Outputs:
        """
        Build and check every output of a prediction.

        Nothing is published unless all of it can be: raises MessageError if
        anything is not finite or a stamp does not fit a
        builtin_interfaces/Time.
        """
        frame, orientation, mean = self.fixed_frame, self.default_orientation, modes[0].mean
        # finite but absurd: a model that cannot be right
        check_position(mean[:, :3], 'prediction')
        path, poses = prediction_cdr(mean, self.phases, duration, start_ns, frame, orientation)
        ellipsoids = mode_ellipsoids([(m.mean, m.cov) for m in modes], self.n_ellipsoids)
        if obstacles:
            gaps = clearance(mean, self.phases, obstacles, duration)
            nearest, gaps = mean[gaps.argmin(axis=1), :3], gaps.min(axis=1)
        else:
            nearest, gaps = np.zeros((0, 3)), np.zeros(0)
        return Outputs(path, poses, ellipsoids, nearest, gaps)

    def tried(self, model, via_points, obstacles):
        """
        Predict on the current scene (or :func:`probe_scene`) and check every output.

        Raises TPProMPError if that fails.
        A model, via-point set or obstacle set becomes current only after this
        succeeded.  No collision-free mode is a valid outcome (an empty Path).
        """
        if all(o in self.poses for o in model.object_names):
            scene = {o: self.poses[o].transform for o in model.object_names}
            start_ns = max(self.poses[o].stamp_ns for o in model.object_names)
        else:
            scene, start_ns = probe_scene(model), 0
        try:
            modes, _ = self.predict(model, scene, via_points, obstacles)
        except InfeasibleObstacleError:
            return
        self.outputs(modes, model.duration, start_ns, obstacles)

    def _publish_obstacles(self, nearest, gaps, start_ns):
        """~/obstacle_markers: the obstacles and the clearance of the published mean from each."""
        self.obstacle_pub.publish(
            obstacle_markers_cdr(
                self.obstacles, nearest, gaps, self.avoidance.margin, start_ns, self.fixed_frame
            )
        )

    def held_back_by_rate(self, now_ns: int) -> bool:
        """
        Tell whether the rate limit holds this prediction back.

        If so a one-shot timer publishes it later.
        Spaced from the start of the last prediction on the node clock, so the
        time a prediction takes is not added to the interval.
        """
        wait = self.rate.wait(now_ns, self.max_rate)
        if wait <= 0:
            return False
        if self.held_back is None:
            self.held_back = self.create_timer(
                wait, self.throttle.guard(self._on_held_back), clock=self.steady
            )
        return True

    def update(self):
        """Publish a new prediction if the scene changed and the rate limit allows."""
        try:
            poses, start_ns = self.current_poses()
        except NotReady as exc:
            level = 'info' if isinstance(exc, Waiting) else 'warning'
            self.throttle.warn(type(exc).__name__, f'not predicting: {exc}', level)
            return
        started = self.now_ns()
        state = {o: self.poses[o] for o in poses}
        if not moved(
            state, self.published, self.min_motion, self.min_rotation
        ) or self.held_back_by_rate(started):
            return
        model = self.model
        try:
            vias = self.via_points(model.duration)
            modes, avoided = self.predict(model, poses, vias, self.obstacles)
            out = self.outputs(modes, model.duration, start_ns, self.obstacles)
        except InfeasibleObstacleError as exc:
            self._publish_infeasible(exc, poses, state, start_ns, started)
            return
        except TPProMPError as exc:
            self.throttle.warn('predict', f'prediction failed, nothing published: {exc}')
            return
        # Path first (the latency that matters); everything goes out as serialized bytes.
        self.path_pub.publish(out.path)
        self.poses_pub.publish(out.poses)
        self.markers_pub.publish(
            uncertainty_markers_cdr(out.ellipsoids, start_ns, self.fixed_frame)
        )
        self._publish_obstacles(out.nearest, out.clearances, start_ns)
        self.published = state
        self.rate.mark(started)
        self._log_obstacle_choice(avoided)

    def _log_obstacle_choice(self, avoided):
        # Logged when the choice changes (which mode, which modes are feasible), not its figures:
        # at 30 Hz
        # those change every time, and a log line costs more than the prediction.
        choice = avoided and (avoided.chosen, tuple(m.feasible for m in avoided.modes))
        if avoided and choice != self.obstacle_choice:
            self.obstacle_choice = choice
            self.log.info(f'obstacles: {avoided.explanation}')

    def _publish_infeasible(self, exc, poses, state, start_ns, started):
        """
        No mode avoids the obstacles: an empty Path and PoseArray (never a colliding plan).

        ~/obstacle_markers shows the clearances of the plain prediction.
        """
        try:
            out = self.outputs(
                self.model.predict_modes(poses, self.phases),
                self.model.duration,
                start_ns,
                self.obstacles,
            )
        except TPProMPError as bad:
            self.throttle.warn('predict', f'prediction failed, nothing published: {bad}')
            return
        self.throttle.warn('infeasible', f'publishing an empty Path: {exc}')
        header = Header(stamp=time_msg(start_ns), frame_id=self.fixed_frame)
        self.path_pub.publish(Path(header=header))
        self.poses_pub.publish(PoseArray(header=header))
        self._publish_obstacles(out.nearest, out.clearances, start_ns)
        self.published = state
        self.rate.mark(started)

    def _on_held_back(self):
        self.destroy_timer(self.held_back)
        self.held_back = None
        self.update()

    # -- ~/condition ------------------------------------------------------------------------------
    def _on_condition(self, request, response):
        """
        GetPlan: ``start`` and ``goal`` are via-points unless left unset.

        frame_id must be the object poses' frame (empty: fixed_frame, noted in
        the log); header.stamp follows the via-point time rule of
        :mod:`tp_promp_ros.nodes.inputs` (absolute, from the plan start like
        ~/path, or a time from start), 0 meaning the start for ``start`` and
        the end for ``goal``; ``tolerance`` is the via-point std in metres
        (0 -> via_point_std).  The persistent ~/via_points apply too.  The
        plan is the conditioned Path for the current object poses; on any
        failure it is empty and the log says why.
        """
        response.plan = Path(header=Header(frame_id=self.fixed_frame))
        notes = []
        try:
            poses, start_ns = self.current_poses()
            vias = self.via_points(self.model.duration) + self._end_via_points(
                request, start_ns, notes
            )
            mean = self.predict(self.model, poses, vias, self.obstacles)[0][0].mean
            check_position(mean[:, :3], 'plan')
            plan = path_msg(
                mean,
                self.phases,
                self.model.duration,
                start_ns,
                self.fixed_frame,
                self.default_orientation,
            )
        except TPProMPError as exc:
            self.log.error(f'~/condition failed, returning an empty plan: {exc}')
            return response
        for note in notes:
            self.log.info(f'~/condition: {note}')
        self.warn_outside('~/condition', poses, vias)
        response.plan = plan
        self.log.info(
            f'~/condition: plan of {len(response.plan.poses)} poses through '
            f'{len(vias)} via-point(s)'
        )
        return response

    def _end_via_points(self, request, start_ns: int, notes: List[str]) -> List[ViaPoint]:
        """Return the via-points of a GetPlan request's start and goal (those set)."""
        tolerance = float(request.tolerance)
        if not (np.isfinite(tolerance) and tolerance >= 0):
            raise NotReady(f'tolerance must be a std >= 0 in metres, got {tolerance}')
        std = float32_std(tolerance) or self.via_point_std
        ends = [
            end_via_point(ps, which, self.fixed_frame, self.model.duration, std, start_ns, notes)
            for which, ps in (('start', request.start), ('goal', request.goal))
        ]
        return [v for v in ends if v is not None]


def main(args=None):
    return run(PredictorNode, args)


if __name__ == '__main__':
    sys.exit(main())
