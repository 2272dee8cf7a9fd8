"""predictor_node: object poses in, the TP-ProMP trajectory for that scene out.

Subscribes one geometry_msgs/PoseStamped topic per object of the model
(``pose_topics.<object>``, default ``/<object>/pose``; the model's task frames,
paired-object frames included, are built from these poses).  When every
object has a valid pose received less than ``pose_timeout`` seconds ago, all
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
Stale, wrong-frame or NaN poses are warned about (throttled) and never
produce a path.

Also: ``~/via_points`` (nav_msgs/Path, persistent via-points conditioning every
prediction; an empty Path clears them), ``~/condition`` (nav_msgs/srv/GetPlan,
start/goal as via-points, see :meth:`PredictorNode._on_condition`),
``~/reload`` (std_srvs/Trigger) and the learner's latched model topic
(``model_topic``, std_msgs/String with the model path).  Via-points constrain
positions only (their orientation is not used), with an isotropic std in metres.

Trust and bounded work.  Models are loaded only from ``model_dir`` (default:
the directory of ``model_path``), only regular files (no FIFO, device, or
symlink out of the directory), and only after the file passed the core's
validation and a full prediction with the new model came out finite; else
the previous model stays and an ERROR says why.  A new via-point or obstacle
set likewise becomes current only after a prediction with it succeeded.
Every output (Path, PoseArray, markers, ~/condition plan) is checked finite,
with stamps a builtin_interfaces/Time can hold, before anything of it is
published.  At most ``max_via_points`` via-points and ``max_obstacles``
obstacles per message are accepted; ``~/condition`` queues up to
``condition_queue_depth`` requests.
"""

import os
import sys
import time
from dataclasses import dataclass
from functools import partial

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from msg_adapters.arrays import MessageError, check_stamps, pose_to_transform, stamp_to_ns
from msg_adapters.bags import default_pose_topic
from msg_adapters.cdr import prediction_path_cdr, prediction_pose_array_cdr, unit_quaternion
from msg_adapters.ros import (EllipsoidMarkers, mode_ellipsoids, obstacle_markers, obstacles_from_markers,
                              obstacles_from_pose_array, path_msg, time_msg, time_to_phase, via_point, via_point_time,
                              via_points_from_path)
from tp_promp_ros.core.demos import MAX_DURATION_S, check_position
from tp_promp_ros.core.errors import ModelFileError, TPProMPError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.model_file import trusted_path
from tp_promp_ros.core.obstacles import AvoidanceConfig, InfeasibleObstacleError, avoid_obstacles, clearance
from tp_promp_ros.core.tppromp import TPProMP

from .common import LATCHED, ConfigError, Throttle, declare, report, run, service_qos, stream_qos

#: Distance (m) between the objects of the scene a model is tried on before any pose arrived.
PROBE_SPACING = 0.3


class NotReady(TPProMPError):
    """No prediction possible right now (no model, missing or stale poses); the text says which."""


class Waiting(NotReady):
    """Nothing to predict from yet (no model, or an object without any pose): normal after start-up, logged as info."""


@dataclass(frozen=True)
class ObjectPose:
    transform: object      # RigidTransform, world <- object
    stamp_ns: int          # header stamp
    received: float        # time.monotonic() at arrival


def file_signature(path):
    """(real path, inode, mtime ns, size) of a file, or None if there is none: tells a rewritten model file apart."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return os.path.realpath(path), st.st_ino, st.st_mtime_ns, st.st_size


@dataclass(frozen=True)
class Outputs:
    """A prediction ready to publish, every part already built and checked finite: serialized Path and
    PoseArray, each mode's ellipsoids, and per obstacle the nearest point of the mean (O, 3) and its clearance (O,)."""

    path: bytes
    poses: bytes
    ellipsoids: list
    nearest: np.ndarray
    clearances: np.ndarray


def probe_scene(model):
    """Object poses to try a model on when not every object has a pose yet: the objects PROBE_SPACING apart
    on a line square to the model's up axis (so every paired frame is defined), identity orientations."""
    up = np.asarray(model.up, dtype=float) / np.linalg.norm(model.up)
    side = np.cross(up, [1.0, 0.0, 0.0])
    if np.linalg.norm(side) < 0.5:
        side = np.cross(up, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    return {o: RigidTransform(b=PROBE_SPACING * i * side) for i, o in enumerate(model.object_names)}


def rotation_angle(A, B):
    """Angle (rad) of the rotation between two rotation matrices."""
    return float(np.arccos(np.clip((np.trace(A.T @ B) - 1.0) / 2.0, -1.0, 1.0)))


class PredictorNode(Node):

    def __init__(self):
        super().__init__('predictor_node')
        self.model_path = declare(self, 'model_path', '', 'Model file to load at start and on ~/reload (inside '
                                  'model_dir; a relative path is taken in model_dir).', read_only=False)
        model_dir = declare(self, 'model_dir', '',
                            'The only directory models are loaded from (model_path, ~/reload, model_topic); '
                            'empty: the directory of model_path.')
        self.fixed_frame = declare(self, 'fixed_frame', 'world',
                                   'frame_id every object pose must have; the frame of all outputs.')
        self.pose_timeout = declare(self, 'pose_timeout', 1.0,
                                    'Seconds after its arrival an object pose counts as current.')
        self.min_motion = declare(self, 'min_motion', 0.001, 'Metres an object must move to trigger a new prediction.')
        self.min_rotation = declare(self, 'min_rotation', 0.01,
                                    'Radians an object must turn to trigger a new prediction.')
        self.max_rate = declare(self, 'max_rate', 50.0, 'At most this many predictions per second (Hz).')
        self.n_points = declare(self, 'n_points', 100, 'Poses per predicted Path, evenly spaced in phase.')
        self.n_ellipsoids = declare(self, 'n_ellipsoids', 10, 'Uncertainty ellipsoids per mode on ~/uncertainty.')
        self.via_point_std = declare(self, 'via_point_std', 0.01,
                                     'Via-point std (m) for ~/via_points, and for ~/condition when tolerance is 0.')
        self.default_orientation = declare(self, 'default_orientation', [0.0, 0.0, 0.0, 1.0],
                                           'Orientation [x, y, z, w] of Path poses when the model is position-only.')
        self.model_topic = declare(self, 'model_topic', '/learner_node/model',
                                   'std_msgs/String topic (latched) announcing a new model file to load.')
        self.obstacles_type = declare(self, 'obstacles_type', 'markers',
                                      "Message type of ~/obstacles: 'markers' (MarkerArray of spheres) or 'poses' "
                                      '(PoseArray, radius obstacle_radius).')
        self.obstacle_radius = declare(self, 'obstacle_radius', 0.05, 'Radius (m) of each PoseArray obstacle.')
        margin = declare(self, 'obstacle_margin', 0.02, 'Clearance (m) the predicted mean keeps from every obstacle.')
        level = declare(self, 'collision_level', 0.05,
                        'Largest accepted per-phase probability of entering an obstacle (0 < level < 0.5).')
        max_sigma = declare(self, 'max_sigma', 3.0,
                            'Largest accepted move of the weights, in learned standard deviations (Mahalanobis).')
        self.max_via_points = declare(self, 'max_via_points', 20,
                                      'Most via-points a ~/via_points message may carry; more is rejected.')
        self.max_obstacles = declare(self, 'max_obstacles', 8, 'Most obstacles a ~/obstacles message may carry; '
                                     'more is rejected.')
        condition_depth = declare(self, 'condition_queue_depth', 100,
                                  '~/condition requests queued while one is served; a larger burst loses requests.')
        qos_depth = declare(self, 'pose_qos_depth', 10, 'History depth of the object pose subscriptions.')
        qos_reliability = declare(self, 'pose_qos_reliability', 'reliable',
                                  "Reliability of the object pose subscriptions: 'reliable' or 'best_effort'.")
        self._check_parameters()
        try:
            self.avoidance = AvoidanceConfig(margin=margin, level=level, max_sigma=max_sigma)
        except TPProMPError as exc:
            raise ConfigError(str(exc)) from None
        self.pose_qos = stream_qos(qos_depth, qos_reliability)
        condition_qos = service_qos(condition_depth)
        base = model_dir or (os.path.dirname(os.path.abspath(self.model_path)) if self.model_path else '')
        self.model_dir = os.path.realpath(base) if base else ''
        self.phases = np.linspace(0.0, 1.0, self.n_points)
        self.throttle = Throttle(self.get_logger())
        guard = self.throttle.guard

        self.path_pub = self.create_publisher(Path, '~/path', LATCHED)
        self.poses_pub = self.create_publisher(PoseArray, '~/poses', LATCHED)
        self.markers_pub = self.create_publisher(MarkerArray, '~/uncertainty', LATCHED)
        self.ellipsoid_markers = EllipsoidMarkers()
        self.obstacle_pub = self.create_publisher(MarkerArray, '~/obstacle_markers', LATCHED)
        obstacle_msg = MarkerArray if self.obstacles_type == 'markers' else PoseArray
        self.create_subscription(obstacle_msg, '~/obstacles', guard(self._on_obstacles), 10)
        self.create_subscription(Path, '~/via_points', guard(self._on_via_points), 10)
        self.create_subscription(String, self.model_topic, guard(self._on_model_topic), LATCHED)
        self.create_service(GetPlan, '~/condition', guard(self._on_condition), qos_profile=condition_qos)
        self.create_service(Trigger, '~/reload', guard(self._on_reload))

        self.model = None
        self.model_signature = None
        self.pose_subs = {}
        self.poses = {}            # object -> ObjectPose, the last valid pose of each model object
        self.via_path = Path()     # the persistent via-points as received
        self.obstacles = []        # core Obstacles of the last valid ~/obstacles message
        self.obstacle_choice = None    # the last obstacle mode choice logged: (chosen, feasible per mode)
        self.published = None      # object -> RigidTransform of the last published prediction
        self.last_prediction = -float('inf')   # monotonic start of the last published prediction
        self.held_back = None      # one-shot timer publishing a change the rate limit held back
        if self.model_path:
            ok, message = self.load(self.model_path)
            report(self.get_logger(), ok, message)
        else:
            self.get_logger().warning(f'no model_path; waiting for a model on {self.model_topic} or ~/reload')

    def _check_parameters(self):
        positive = {'pose_timeout': self.pose_timeout, 'max_rate': self.max_rate, 'via_point_std': self.via_point_std}
        for name, value in positive.items():
            if not value > 0:
                raise ConfigError(f'parameter {name} must be > 0, got {value}')
        for name, value in {'min_motion': self.min_motion, 'min_rotation': self.min_rotation}.items():
            if not value >= 0:
                raise ConfigError(f'parameter {name} must be >= 0, got {value}')
        if self.n_points < 2:
            raise ConfigError(f'parameter n_points must be >= 2, got {self.n_points}')
        if self.n_ellipsoids < 0:
            raise ConfigError(f'parameter n_ellipsoids must be >= 0, got {self.n_ellipsoids}')
        if not self.fixed_frame:
            raise ConfigError('parameter fixed_frame is empty')
        if self.obstacles_type not in ('markers', 'poses'):
            raise ConfigError(f"parameter obstacles_type must be 'markers' or 'poses', got {self.obstacles_type!r}")
        if not self.obstacle_radius > 0:
            raise ConfigError(f'parameter obstacle_radius must be > 0, got {self.obstacle_radius}')
        for name, value in {'max_via_points': self.max_via_points, 'max_obstacles': self.max_obstacles}.items():
            if value < 0:
                raise ConfigError(f'parameter {name} must be >= 0, got {value}')
        try:
            self.default_orientation = unit_quaternion(self.default_orientation, 'parameter default_orientation')
        except TPProMPError as exc:
            raise ConfigError(str(exc)) from None

    def ready_info(self):
        if self.model is None:
            return 'no model'
        return (f'model={self.model_path} objects={",".join(self.model.object_names)} '
                f'frames={",".join(self.model.frame_names)}')

    # -- model ------------------------------------------------------------------------------------
    def load(self, path):
        """Load a model file from model_dir and try it; (success, message).  On failure the current model stays."""
        try:
            real = trusted_path(path, self.model_dir)
            signature = file_signature(real)
            model = TPProMP.load(real)
            try:
                self.tried(model, [], [])
            except TPProMPError as exc:
                raise ModelFileError(f'{real}: a prediction with this model fails: {exc}') from None
        except (TPProMPError, OSError) as exc:
            kept = 'keeping the current model' if self.model is not None else 'no model loaded'
            return False, f'model load failed, {kept}: {exc}'
        self.model, self.model_path, self.model_signature = model, path, signature
        for obj in [o for o in self.pose_subs if o not in model.object_names]:
            self.destroy_subscription(self.pose_subs.pop(obj))
            self.poses.pop(obj, None)
        for obj in model.object_names:
            if obj not in self.pose_subs:
                name = f'pose_topics.{obj}'
                topic = (self.get_parameter(name).value if self.has_parameter(name) else
                         declare(self, name, default_pose_topic(obj), f'PoseStamped topic of object {obj}.'))
                self.pose_subs[obj] = self.create_subscription(
                    PoseStamped, topic, self.throttle.guard(partial(self._on_pose, obj), f'{obj} pose'), self.pose_qos)
        self.published = None
        self.update()
        topics = {o: self.get_parameter(f'pose_topics.{o}').value for o in model.object_names}
        return True, (f'loaded model {path}: objects on {topics}, frames {list(model.frame_names)}, {model.dim}-D, '
                      f'{model.n_components} mode(s), '
                      f'duration {model.duration:.3f} s')

    def _on_reload(self, request, response):
        response.success, response.message = self.load(self.get_parameter('model_path').value)
        report(self.get_logger(), response.success, f'~/reload: {response.message}')
        return response

    def _on_model_topic(self, msg):
        if self.model is not None and file_signature(msg.data) == self.model_signature:
            self.get_logger().info(f'{self.model_topic}: {msg.data} is the model already loaded')
            return
        ok, message = self.load(msg.data)
        if ok:
            self.set_parameters([Parameter('model_path', Parameter.Type.STRING, msg.data)])
        report(self.get_logger(), ok, f'{self.model_topic}: {message}')

    # -- inputs -----------------------------------------------------------------------------------
    def _on_pose(self, obj, msg):
        if msg.header.frame_id != self.fixed_frame:
            self.throttle.warn(('frame_id', obj), f'{obj}: pose in frame {msg.header.frame_id!r}, expected '
                                                  f'fixed_frame {self.fixed_frame!r}; ignored')
            return
        stamp_ns = stamp_to_ns(msg.header.stamp)
        try:
            transform = pose_to_transform(msg, obj)
        except TPProMPError as exc:
            self.throttle.warn(('invalid', obj), f'{exc}; ignored')
            return
        try:
            # The Path is stamped from this stamp to duration later: both ends must fit a builtin_interfaces/Time.
            check_stamps([stamp_ns, stamp_ns + int(self.model.duration * 1e9)], f'{obj}: Path from this pose')
        except MessageError as exc:
            self.throttle.warn(('stamp', obj), f'{exc}; ignored')
            return
        self.poses[obj] = ObjectPose(transform, stamp_ns, time.monotonic())
        self.update()

    def via_points(self, path, duration):
        """The ViaPoints of a via-point Path for a model lasting ``duration`` s; MessageError beyond max_via_points."""
        if len(path.poses) > self.max_via_points:
            raise MessageError(f'{len(path.poses)} via-points, more than max_via_points = {self.max_via_points}')
        return via_points_from_path(path, self.fixed_frame, duration, self.via_point_std)

    def _on_via_points(self, msg):
        try:
            # Without a model, checked against the longest model there can be (the rest once one is loaded).
            vias = self.via_points(msg, self.model.duration if self.model else MAX_DURATION_S)
            if self.model is not None:
                self.tried(self.model, vias, self.obstacles)
        except TPProMPError as exc:
            kept = len(self.via_path.poses)
            self.get_logger().error(f'~/via_points rejected, keeping the previous {kept}: {exc}')
            return
        self.via_path = msg
        self.get_logger().info(f'~/via_points: {len(msg.poses)} via-point(s)')
        self.published = None
        self.update()

    def _on_obstacles(self, msg):
        try:
            entries = (sum(m.action != m.DELETEALL for m in msg.markers) if self.obstacles_type == 'markers'
                       else len(msg.poses))
            if entries > self.max_obstacles:
                raise MessageError(f'{entries} obstacles, more than max_obstacles = {self.max_obstacles}')
            if self.obstacles_type == 'markers':
                obstacles = obstacles_from_markers(msg, self.fixed_frame)
            else:
                obstacles = obstacles_from_pose_array(msg, self.fixed_frame, self.obstacle_radius)
            if self.model is not None:
                self.tried(self.model, self.via_points(self.via_path, self.model.duration), obstacles)
        except TPProMPError as exc:
            self.get_logger().error(f'~/obstacles rejected, keeping the previous {len(self.obstacles)}: {exc}')
            return
        self.obstacles, self.obstacle_choice = obstacles, None
        self.get_logger().info(f'~/obstacles: {len(obstacles)} obstacle(s)')
        self.published = None
        self.update()

    # -- prediction -------------------------------------------------------------------------------
    def current_poses(self):
        """(object -> RigidTransform, newest stamp ns) for the model's objects, or NotReady saying why."""
        if self.model is None:
            raise Waiting('no model loaded')
        missing = [o for o in self.model.object_names if o not in self.poses]
        if missing:
            raise Waiting(f'no pose yet for {missing}')
        now = time.monotonic()
        stale = {f: now - p.received for f, p in self.poses.items() if now - p.received > self.pose_timeout}
        if stale:
            ages = ', '.join(f'{f} {age:.2f} s old' for f, age in stale.items())
            raise NotReady(f'stale pose ({ages}; pose_timeout {self.pose_timeout} s)')
        return ({o: self.poses[o].transform for o in self.model.object_names},
                max(p.stamp_ns for p in self.poses.values()))

    def predict(self, model, poses, via_points, obstacles):
        """(every mode, most probable first, at self.phases in the world frame; the ObstacleResult or None)
        of ``model`` conditioned on the via-points if any and steered clear of the obstacles if any
        (InfeasibleObstacleError when no mode can be)."""
        result = None
        if via_points:
            model = model.condition(poses, via_points)
        if obstacles:
            result = avoid_obstacles(model, poses, obstacles, self.avoidance)
            model = result.model
        return model.predict_modes(poses, self.phases), result

    def outputs(self, modes, duration, start_ns, obstacles):
        """Every output of a prediction built and checked (MessageError if anything is not finite or a stamp
        does not fit a builtin_interfaces/Time), so nothing is published unless all of it can be."""
        frame, orientation, mean = self.fixed_frame, self.default_orientation, modes[0].mean
        check_position(mean[:, :3], 'prediction')           # finite but absurd: a model that cannot be right
        path = prediction_path_cdr(mean, self.phases, duration, start_ns, frame, orientation)
        poses = prediction_pose_array_cdr(mean, start_ns, frame, orientation)
        ellipsoids = mode_ellipsoids([(m.mean, m.cov) for m in modes], self.n_ellipsoids)
        if obstacles:
            gaps = clearance(mean, self.phases, obstacles, duration)
            nearest, gaps = mean[gaps.argmin(axis=1), :3], gaps.min(axis=1)
        else:
            nearest, gaps = np.zeros((0, 3)), np.zeros(0)
        return Outputs(path, poses, ellipsoids, nearest, gaps)

    def tried(self, model, via_points, obstacles):
        """Predict with ``model``, via-points and obstacles on the current scene (or, before every object has a
        pose, on :func:`probe_scene`) and check every output; raises TPProMPError if that fails.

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
        self.obstacle_pub.publish(obstacle_markers(self.obstacles, nearest, gaps, self.avoidance.margin, start_ns,
                                                   self.fixed_frame))

    def _moved(self, poses):
        if self.published is None:
            return True
        for f, T in poses.items():
            old = self.published[f]
            if np.linalg.norm(T.b - old.b) > self.min_motion or rotation_angle(T.A, old.A) > self.min_rotation:
                return True
        return False

    def update(self):
        """Publish a new prediction if the scene changed and the rate limit allows."""
        try:
            poses, start_ns = self.current_poses()
        except NotReady as exc:
            level = 'info' if isinstance(exc, Waiting) else 'warning'
            self.throttle.warn(type(exc).__name__, f'not predicting: {exc}', level)
            return
        if not self._moved(poses):
            return
        # Spaced from the start of the last prediction, so the time a prediction takes is not added to the interval.
        started = time.monotonic()
        wait = self.last_prediction + 1.0 / self.max_rate - started
        if wait > 0:
            if self.held_back is None:
                self.held_back = self.create_timer(wait, self.throttle.guard(self._on_held_back))
            return
        model = self.model
        try:
            vias = self.via_points(self.via_path, model.duration)
            modes, avoided = self.predict(model, poses, vias, self.obstacles)
            out = self.outputs(modes, model.duration, start_ns, self.obstacles)
        except InfeasibleObstacleError as exc:
            self._publish_infeasible(exc, poses, start_ns, started)
            return
        except TPProMPError as exc:
            self.throttle.warn('predict', f'prediction failed, nothing published: {exc}')
            return
        # Path first (the latency that matters), as serialized bytes; the markers are message objects.
        self.path_pub.publish(out.path)
        self.poses_pub.publish(out.poses)
        self.markers_pub.publish(self.ellipsoid_markers(out.ellipsoids, start_ns, self.fixed_frame))
        self._publish_obstacles(out.nearest, out.clearances, start_ns)
        self.published, self.last_prediction = poses, started
        # Logged when the choice changes (which mode, which modes are feasible), not its figures: at 30 Hz
        # those change every time, and a log line costs more than the prediction.
        choice = avoided and (avoided.chosen, tuple(m.feasible for m in avoided.modes))
        if avoided and choice != self.obstacle_choice:
            self.obstacle_choice = choice
            self.get_logger().info(f'obstacles: {avoided.explanation}')

    def _publish_infeasible(self, exc, poses, start_ns, started):
        """No mode avoids the obstacles: an empty Path and PoseArray (never a colliding plan), and the clearances
        of the plain prediction."""
        try:
            out = self.outputs(self.model.predict_modes(poses, self.phases), self.model.duration, start_ns,
                               self.obstacles)
        except TPProMPError as bad:
            self.throttle.warn('predict', f'prediction failed, nothing published: {bad}')
            return
        self.throttle.warn('infeasible', f'publishing an empty Path: {exc}')
        header = Header(stamp=time_msg(start_ns), frame_id=self.fixed_frame)
        self.path_pub.publish(Path(header=header))
        self.poses_pub.publish(PoseArray(header=header))
        self._publish_obstacles(out.nearest, out.clearances, start_ns)
        self.published, self.last_prediction = poses, started

    def _on_held_back(self):
        self.destroy_timer(self.held_back)
        self.held_back = None
        self.update()

    # -- ~/condition ------------------------------------------------------------------------------
    def _on_condition(self, request, response):
        """GetPlan: ``start`` and ``goal`` are via-points when their header.frame_id is set.

        frame_id must be the object poses' frame; header.stamp is the time from
        trajectory start (0 means the start for ``start`` and the end for
        ``goal``); ``tolerance`` is the via-point std in metres (0 ->
        via_point_std).  The persistent ~/via_points apply too.  The plan is
        the conditioned Path for the current object poses; on any failure it
        is empty and the log says why.
        """
        response.plan = Path(header=Header(frame_id=self.fixed_frame))
        try:
            poses, start_ns = self.current_poses()
            duration = self.model.duration
            tolerance = float(request.tolerance)
            if not (np.isfinite(tolerance) and tolerance >= 0):
                raise NotReady(f'tolerance must be a std >= 0 in metres, got {tolerance}')
            std = tolerance or self.via_point_std
            vias = self.via_points(self.via_path, duration)
            for which, ps, zero_phase in (('start', request.start, 0.0), ('goal', request.goal, 1.0)):
                if not ps.header.frame_id:
                    continue
                if ps.header.frame_id != self.fixed_frame:
                    raise NotReady(f'{which} frame_id {ps.header.frame_id!r} is not the object poses\' frame '
                                   f'{self.fixed_frame!r}')
                t = via_point_time(ps)
                vias.append(via_point(ps, time_to_phase(t, duration, which) if t else zero_phase, std, which))
            mean = self.predict(self.model, poses, vias, self.obstacles)[0][0].mean
            check_position(mean[:, :3], 'plan')
            plan = path_msg(mean, self.phases, duration, start_ns, self.fixed_frame, self.default_orientation)
        except TPProMPError as exc:
            self.get_logger().error(f'~/condition failed, returning an empty plan: {exc}')
            return response
        response.plan = plan
        self.get_logger().info(f'~/condition: plan of {len(response.plan.poses)} poses through '
                               f'{len(vias)} via-point(s)')
        return response


def main(args=None):
    return run(PredictorNode, args)


if __name__ == '__main__':
    sys.exit(main())
