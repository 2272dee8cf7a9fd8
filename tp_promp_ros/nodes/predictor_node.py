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
predictor_node: object poses in, the TP-ProMP trajectory for that scene out (README, "Prediction").

The ROS shell: scene and settings :mod:`.scene`, model trust and budget :mod:`.model_source`,
the prediction on one plan per model and ``n_points`` and its outputs :mod:`.prediction` and
:mod:`.publishers`, the input rules :mod:`.inputs`, the observed gripper :mod:`.observed`.
"""

from functools import partial
import sys
from typing import Sequence, Tuple

from geometry_msgs.msg import PoseArray, PoseStamped, TransformStamped
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header, String
from std_srvs.srv import Trigger
from tp_promp_ros.core.demos import MAX_DURATION_S
from tp_promp_ros.core.errors import TPProMPError
from visualization_msgs.msg import MarkerArray

from .common import (ConfigError, declare, judge_changes, LATCHED, OneShot, PrintableLogger,
                     report, run, service_qos, stream_qos, Throttle)
from .model_source import ModelSource, OverBudget, trust_root
from .observed import Follower, SILENCE_CHECK_S
from .parameters import component_weights, over_budget, pose_topic, PREDICTOR
from .prediction import condition_plan, obstacle_set_tried, streamed_step, tried, via_point_set
from .publishers import Publishers
from .scene import AVOIDANCE, BadPose, NotReady, read_pose, Scene, Settings, TUNABLE, Waiting


class PredictorNode(Node):

    def __init__(self):
        super().__init__('predictor_node')
        self.log = PrintableLogger(self.get_logger())  # every line: outside text is escaped
        values = {name: declare(self, name, spec) for name, spec in PREDICTOR.items()}
        self.model_path, self.fixed_frame = values['model_path'], values['fixed_frame']
        self.model_topic, self.obstacles_type = values['model_topic'], values['obstacles_type']
        self.observed_topic, self.follower = values['observed_topic'], Follower()
        self.observed_transform = values['observed_type'] == 'TransformStamped'
        # Read-only: they bound the work of every prediction (see over_budget).
        self.max_via_points, self.max_obstacles = values['max_via_points'], values['max_obstacles']
        if not self.fixed_frame:
            raise ConfigError('parameter fixed_frame is empty')
        try:
            self.settings = Settings.of(values)
        except TPProMPError as exc:
            raise ConfigError(f'parameter {exc}') from None
        judge_changes(self, self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        self.pose_qos = stream_qos(values['pose_qos_depth'], values['pose_qos_reliability'])
        root, path = trust_root(values['model_dir'], self.model_path)
        self.source, self.scene, self.pose_subs = ModelSource(root), Scene(), {}
        if path != self.model_path:  # made absolute: ~/reload must not join it to model_dir again
            self.model_path = path
            self.set_parameters([Parameter('model_path', Parameter.Type.STRING, path)])
        self.throttle = Throttle(self.log)
        self._create_interfaces(service_qos(values['condition_queue_depth']))
        if self.model_path:
            report(self.log, *self.load(self.model_path, at_start=True))
        else:
            self.log.warning(f'no model_path; waiting for a model on {self.model_topic} or '
                             '~/reload')

    def _create_interfaces(self, condition_qos):
        guard = self.throttle.guard
        # on the steady clock: a node clock set back cannot strand a prediction held back
        self.held_back = OneShot(self, Clock(clock_type=ClockType.STEADY_TIME), guard(self.update))
        self.outputs = Publishers(self, self.fixed_frame, self.observed_topic)
        if self.observed_topic:
            self.create_subscription(TransformStamped if self.observed_transform else PoseStamped,
                                     self.observed_topic, guard(self._on_observed, 'gripper pose'),
                                     self.pose_qos, raw=True)
            # silence ends a followed motion also when no other input comes to notice it
            self.create_timer(SILENCE_CHECK_S, guard(self._on_silence_check))
        obstacle_msg = MarkerArray if self.obstacles_type == 'markers' else PoseArray
        self.create_subscription(obstacle_msg, '~/obstacles', guard(self._on_obstacles), 10)
        self.create_subscription(Path, '~/via_points', guard(self._on_via_points), 10)
        self.create_subscription(String, self.model_topic, guard(self._on_model_topic), LATCHED)
        self.create_service(GetPlan, '~/condition', guard(self._on_condition),
                            qos_profile=condition_qos)
        self.create_service(Trigger, '~/reload', guard(self._on_reload))

    # -- parameters: checked while being set, applied once set ------------------------------------
    def _on_set_parameters(self, parameters: Sequence[Parameter]) -> SetParametersResult:
        try:
            settings = self.settings.changed({p.name: p.value for p in parameters})
        except TPProMPError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        model = self.source.model
        reason = model and over_budget(settings.n_points, component_weights(model),
                                       self.max_via_points)
        return SetParametersResult(successful=not reason, reason=reason or '')

    def _after_set_parameters(self, parameters: Sequence[Parameter]) -> None:
        if not any(p.name in TUNABLE or p.name in AVOIDANCE for p in parameters):
            return
        settings = self.settings.changed({p.name: p.value for p in parameters})
        if settings.n_points != self.settings.n_points:
            self.source.replan(settings.phases)  # the one plan per model and n_points
        self.settings = settings
        self._changed('parameters set: ' + ', '.join(f'{p.name}={p.value}' for p in parameters),
                      self.source.model is not None)

    def _changed(self, line: str, update: bool = True) -> None:
        """Log what changed; the next update publishes whether or not an object moved."""
        self.log.info(line)
        self.scene.published = None
        if update:
            self.update()

    def ready_info(self):
        return self.source.ready(self.model_path)

    # -- model ------------------------------------------------------------------------------------
    def load(self, path: str, at_start: bool = False) -> Tuple[bool, str]:
        """Load a model file, try it: (success, message); at start, OverBudget ends the node."""
        try:
            model = self.source.load(path, self.settings.phases, self.max_via_points, partial(
                tried, scene=self.scene, via_points=[], obstacles=[], settings=self.settings,
                frame=self.fixed_frame))
        except (TPProMPError, OSError) as exc:
            if at_start and isinstance(exc, OverBudget):
                raise ConfigError(f'model_path {exc}') from None
            return False, self.source.failure(exc)
        self.model_path = path
        self.follower.stop()
        self._subscribe_poses(model)
        self.scene.published = None
        self.update()
        topics = {o: self.get_parameter(f'pose_topics.{o}').value for o in model.object_names}
        return True, self.source.loaded(path, topics)

    def _subscribe_poses(self, model):
        """One pose subscription per object of ``model`` (topic parameter pose_topics.<object>)."""
        for obj in [o for o in self.pose_subs if o not in model.object_names]:
            self.destroy_subscription(self.pose_subs.pop(obj))
        self.scene.keep(model.object_names)
        for obj in (o for o in model.object_names if o not in self.pose_subs):
            name = f'pose_topics.{obj}'
            topic = (self.get_parameter(name).value if self.has_parameter(name) else
                     declare(self, name, pose_topic(obj)))
            callback = self.throttle.guard(partial(self._on_pose, obj), f'{obj} pose')  # raw: cdr
            self.pose_subs[obj] = self.create_subscription(PoseStamped, topic, callback,
                                                           self.pose_qos, raw=True)

    def _on_reload(self, request, response):
        response.success, response.message = self.load(self.get_parameter('model_path').value)
        report(self.log, response.success, f'~/reload: {response.message}')
        return response

    def _on_model_topic(self, msg):
        if self.source.is_current(msg.data):
            self.log.info(f'{self.model_topic}: {msg.data} is the model already loaded')
            return
        ok, message = self.load(msg.data)
        if ok:
            self.set_parameters([Parameter('model_path', Parameter.Type.STRING, msg.data)])
        report(self.log, ok, f'{self.model_topic}: {message}')

    # -- inputs -----------------------------------------------------------------------------------
    def now_ns(self) -> int:
        """Return the node clock in ns (ROS time: /clock with use_sim_time); log a jump back."""
        now = self.get_clock().now().nanoseconds
        self.follower.tick(now)
        if back := self.scene.tick(now):
            self.log.info(f'node clock went back {back / 1e9:.3f} s (a replay restarting, --loop, '
                          'a simulator reset): pose ages and the rate limit restart from now')
        return now

    def _on_pose(self, obj, raw):
        """Take a serialized PoseStamped of ``obj``: checked, stored, and predicted from."""
        try:
            pose = read_pose(raw, obj, self.fixed_frame, self.source.model.duration, self.now_ns())
        except BadPose as exc:
            return self.throttle.warn((exc.kind, obj), str(exc))
        self.scene.take(obj, pose)
        self.update()

    def _on_observed(self, raw):
        """Take a serialized gripper PoseStamped (:class:`.observed.Follower`), then update."""
        try:
            event = self.follower.add(read_pose(raw, 'gripper', self.fixed_frame, MAX_DURATION_S,
                                                self.now_ns(), self.observed_transform),
                                      self.settings)
        except BadPose as exc:
            return self.throttle.warn((exc.kind, 'gripper'), str(exc))
        return self._changed(f'{self.observed_topic}: gripper motion {event}') if event else (
            self.update())

    def _on_silence_check(self):
        if silent := self.follower.silent(self.now_ns(), self.settings):
            self.follower.stop()  # ~/progress empty, with or without a prediction: update
            self._changed(f'{silent}: the observed motion is followed no more')

    def _on_via_points(self, msg):
        try:
            points, lines = via_point_set(msg, self.source.plan, self.scene, self.settings,
                                          self.fixed_frame, self.max_via_points)
        except TPProMPError as exc:
            return self.log.error(f'~/via_points rejected, keeping the previous '
                                  f'{len(self.scene.via_times)}: {exc}')
        for level, text in lines[:-1]:
            getattr(self.log, level)(text)
        self.scene.via_times = points
        self._changed(lines[-1][1])

    def _on_obstacles(self, msg):
        try:
            obstacles = obstacle_set_tried(msg, self.obstacles_type, self.source.plan, self.scene,
                                           self.settings, self.fixed_frame, self.max_obstacles)
        except TPProMPError as exc:
            return self.log.error(f'~/obstacles rejected, keeping the previous '
                                  f'{len(self.scene.obstacles)}: {exc}')
        self.scene.obstacles, self.outputs.obstacle_choice = obstacles, None  # log the next
        self._changed(f'~/obstacles: {len(obstacles)} obstacle(s)')

    # -- prediction -------------------------------------------------------------------------------
    def current_poses(self):
        """Return (object -> pose, plan start ns) when every pose is current, else NotReady."""
        model = self.source.model
        return self.scene.current(model and model.object_names, self.now_ns(),
                                  self.settings.pose_timeout)

    def held_back_by_rate(self, now_ns: int) -> bool:
        """Tell whether the rate limit holds this prediction back (a timer publishes it later)."""
        wait = self.scene.rate.wait(now_ns, self.settings.max_rate)
        if wait > 0:
            self.held_back.arm(wait)
        return wait > 0

    def update(self):
        """Publish a new prediction if the scene changed and the rate limit allows."""
        if not self.follower.moving:  # none followed (a new model, a rest): ~/progress empty
            self.outputs.progress()  # now, whether or not a prediction follows
        try:
            poses, start_ns = self.current_poses()
        except NotReady as exc:
            return self.throttle.warn(type(exc).__name__, f'not predicting: {exc}',
                                      'info' if isinstance(exc, Waiting) else 'warning')
        started, objects = self.now_ns(), list(poses)
        if left := self.follower.left(self.scene, started, self.settings):
            return self._changed(f'{left}: the observed motion is followed no more')
        moving = self.follower.moving
        if not (self.follower.due(started, self.settings) if moving else
                self.scene.due(objects, self.settings) and not self.held_back_by_rate(started)):
            return
        try:
            step, stamp_ns, seen = streamed_step(self.source.plan, self.scene, self.follower,
                                                 poses, start_ns, started, self.settings,
                                                 self.fixed_frame)
        except TPProMPError as exc:
            return self.throttle.warn('predict', f'prediction failed, nothing published: {exc}')
        self.outputs.prediction(step, stamp_ns, self.scene.obstacles, self.settings, seen)
        if not moving:
            self.scene.published_at(objects, started)
        elif over := self.follower.spent():
            self.throttle.warn('observe budget', over)

    def _on_condition(self, request, response):
        """GetPlan: :func:`.prediction.condition_plan`; on any failure an empty plan, and why."""
        response.plan = Path(header=Header(frame_id=self.fixed_frame))
        try:
            poses, start_ns = self.current_poses()
            plan, lines = condition_plan(request, self.source.plan, poses, start_ns, self.scene,
                                         self.settings, self.fixed_frame)
        except TPProMPError as exc:
            self.log.error(f'~/condition failed, returning an empty plan: {exc}')
            return response
        for level, text in lines:
            getattr(self.log, level)(text)
        response.plan = plan
        return response


def main(args=None):
    return run(PredictorNode, args)


if __name__ == '__main__':
    sys.exit(main())
