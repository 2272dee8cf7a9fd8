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
The predictor's prediction on its plan, and every output built and checked before publishing.

The node holds one :class:`~tp_promp_ros.core.tppromp.PredictionPlan` per
model and ``n_points`` (``model.at_phases(settings.phases)``).  A plain
prediction is ``plan.predict_modes`` (the modes after the first at their
ellipsoids' phases alone: :func:`predicted_modes`), one with via-points
``plan.condition(...).predict_modes``; obstacles steer the model itself
(:func:`~tp_promp_ros.core.obstacles.avoid_obstacles`), whose plan is built
only when a mode had to move.  A new via-point or obstacle set is tried on
the plan before it becomes current (:func:`tried`); ``~/condition`` is
:func:`condition_plan`.  Functions that log return their lines, (level,
text), for the node to write.
"""

from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

from geometry_msgs.msg import PoseArray
from msg_adapters.cdr import prediction_cdr
from msg_adapters.ros import (ellipsoid_phases, mode_ellipsoids, obstacle_markers_cdr, path_msg,
                              time_msg, uncertainty_markers_cdr)
from nav_msgs.msg import Path as PathMsg
import numpy as np
from std_msgs.msg import Header
from tp_promp_ros.core.demos import check_position, MAX_DURATION_S, ViaPoint
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.observe import Observation
from tp_promp_ros.core.obstacles import (avoid_obstacles, clearance, InfeasibleObstacleError,
                                         Obstacle, ObstacleResult)
from tp_promp_ros.core.tppromp import Mode, PredictionPlan

from .inputs import (as_via_points, obstacle_set, outside_warnings, probe_scene,
                     request_via_points, timed_points)
from .observed import Follower
from .scene import Scene, Settings


#: A line for the node's log: (level 'info' or 'warning', text).
Line = Tuple[str, str]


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


def predicted_modes(plan: PredictionPlan, poses: Dict[str, RigidTransform],
                    settings: Settings) -> List[Mode]:
    """
    Return ``plan.predict_modes``, the modes after the first at the ellipsoid phases alone.

    All that :func:`outputs` reads of them (their ellipsoids, at all of their phases: the
    ``n_ellipsoids`` phases of a mode of that many): the rest of them is not fused.
    """
    return plan.predict_modes(poses, ellipsoid_phases(len(plan.phases), settings.n_ellipsoids))


def predict(plan: PredictionPlan, poses: Dict[str, RigidTransform],
            via_points: Sequence[ViaPoint], obstacles: Sequence[Obstacle],
            settings: Settings) -> Tuple[List[Mode], Optional[ObstacleResult]]:
    """
    Predict every mode, most probable first; the ObstacleResult or None.

    The modes are in the world frame, conditioned on the via-points if any
    and steered clear of the obstacles if any (InfeasibleObstacleError when
    no mode can be); the first at the plan's phases, the others at the ellipsoid
    phases (:func:`predicted_modes`).
    """
    if not obstacles:
        if via_points:
            plan = plan.condition(poses, via_points)
        return predicted_modes(plan, poses, settings), None
    model = plan.model.condition(poses, via_points) if via_points else plan.model
    result = avoid_obstacles(model, poses, obstacles, settings.avoidance)
    if result.model is not plan.model:
        plan = result.model.at_phases(plan.phases)
    return predicted_modes(plan, poses, settings), result


def outputs(modes: Sequence[Mode], plan: PredictionPlan, start_ns: int,
            obstacles: Sequence[Obstacle], settings: Settings, frame: str,
            from_phase: float = 0.0) -> Outputs:
    """
    Build and check every output of a prediction, in ``frame``.

    Path pose k is stamped ``start_ns + (phase_k - from_phase) duration`` (``from_phase``: the
    phase at ``start_ns``, that of an observed motion now).  Nothing is published unless all
    of it can be: raises MessageError if anything is not finite or a stamp does not fit a
    builtin_interfaces/Time.
    """
    mean, duration = modes[0].mean, plan.model.duration
    check_position(mean[:, :3], 'prediction')  # finite but absurd: a model that cannot be right
    path, poses = prediction_cdr(mean, plan.phases - from_phase, duration, start_ns, frame,
                                 settings.default_orientation)
    ellipsoids = mode_ellipsoids([(m.mean, m.cov) for m in modes], settings.n_ellipsoids)
    if obstacles:
        gaps = clearance(mean, plan.phases, obstacles, duration)
        nearest, gaps = mean[gaps.argmin(axis=1), :3], gaps.min(axis=1)
    else:
        nearest, gaps = np.zeros((0, 3)), np.zeros(0)
    return Outputs(path, poses, ellipsoids, nearest, gaps)


def prediction_step(plan: PredictionPlan, poses: Dict[str, RigidTransform], start_ns: int,
                    via_points: Sequence[ViaPoint], obstacles: Sequence[Obstacle],
                    settings: Settings, frame: str, from_phase: float = 0.0
                    ) -> Tuple[Outputs, Optional[ObstacleResult],
                               Optional[InfeasibleObstacleError]]:
    """
    Return the outputs of a streamed prediction, its ObstacleResult, and why none is feasible.

    When no mode avoids the obstacles (the third item, else None) the outputs are those of the
    plain prediction, for the clearances shown; the node then publishes an empty Path.
    ``from_phase``: :func:`outputs`.  Raises TPProMPError when the prediction fails.
    """
    try:
        modes, avoided = predict(plan, poses, via_points, obstacles, settings)
        infeasible = None
    except InfeasibleObstacleError as exc:
        modes, avoided, infeasible = predicted_modes(plan, poses, settings), None, exc
    return (outputs(modes, plan, start_ns, obstacles, settings, frame, from_phase), avoided,
            infeasible)


def observed_step(seen: Observation, poses: Dict[str, RigidTransform], now_ns: int,
                  via_times: Sequence[Any], obstacles: Sequence[Obstacle], settings: Settings,
                  frame: str) -> Tuple[Outputs, Optional[ObstacleResult],
                                       Optional[InfeasibleObstacleError]]:
    """
    Return :func:`prediction_step` of the rest of an observed motion, from its phase on.

    ``seen`` is the motion's observation (``TPProMP.observe``); its conditioned model is
    predicted at ``n_points`` phases from ``seen.phase`` to 1, the Path stamped from ``now_ns``
    (the phase now) on: pose k at now + (phase_k - seen.phase) x the estimated duration.  The
    persistent via-points (``via_times``, s from the motion start) and obstacles apply on top.
    """
    model = seen.model
    plan = model.at_phases(np.linspace(seen.phase, 1.0, settings.n_points))
    vias = as_via_points(via_times, model.duration, settings.via_point_std)
    return prediction_step(plan, poses, now_ns, vias, obstacles, settings, frame, seen.phase)


def streamed_step(plan: PredictionPlan, scene: Scene, follower: Follower,
                  poses: Dict[str, RigidTransform], start_ns: int, now_ns: int,
                  settings: Settings, frame: str) -> Tuple[Any, int, Optional[Observation]]:
    """
    Return a streamed prediction: (prediction step, its Path's start ns, Observation or None).

    While ``follower`` follows a motion, the re-estimation from it and the rest of the motion
    from now (:func:`observed_step`, stamped from ``now_ns``), both in the object poses the
    motion's first re-estimation took (:meth:`.observed.Follower.observe`); else the scene-only
    :func:`prediction_step` of ``plan``, stamped from ``start_ns``.  The persistent via-points
    and obstacles of ``scene`` apply to both.  Raises TPProMPError when the prediction fails.
    """
    if follower.moving:
        seen = follower.observe(plan.model, {o: scene.poses[o] for o in poses}, now_ns)
        return (observed_step(seen, follower.transforms(), now_ns, scene.via_times,
                              scene.obstacles, settings, frame), now_ns, seen)
    vias = as_via_points(scene.via_times, plan.model.duration, settings.via_point_std)
    return (prediction_step(plan, poses, start_ns, vias, scene.obstacles, settings, frame),
            start_ns, None)


def messages(out: Outputs, infeasible: bool, start_ns: int, obstacles: Sequence[Obstacle],
             settings: Settings, frame: str) -> Tuple[Any, Any, Optional[bytes], bytes]:
    """
    Return what a prediction publishes: Path, PoseArray, ~/uncertainty, ~/obstacle_markers.

    Serialized (the Path first: the latency that matters).  ``infeasible`` (no
    mode avoids the obstacles): an empty Path and PoseArray, never a colliding
    plan, and no ~/uncertainty (None).  The obstacle markers show the
    clearance of the mean of ``out`` either way.
    """
    obstacle_markers = obstacle_markers_cdr(obstacles, out.nearest, out.clearances,
                                            settings.avoidance.margin, start_ns, frame)
    if infeasible:
        header = Header(stamp=time_msg(start_ns), frame_id=frame)
        return PathMsg(header=header), PoseArray(header=header), None, obstacle_markers
    return (out.path, out.poses, uncertainty_markers_cdr(out.ellipsoids, start_ns, frame),
            obstacle_markers)


def condition_plan(request, plan: PredictionPlan, poses: Dict[str, RigidTransform], start_ns: int,
                   scene: Scene, settings: Settings, frame: str) -> Tuple[Any, List[Line]]:
    """
    Return the ~/condition (GetPlan) Path through ``start`` and ``goal`` and the lines to log.

    The persistent via-points and obstacles of ``scene`` apply too; ``start``
    and ``goal`` follow :func:`.inputs.request_via_points`.  Raises
    TPProMPError saying why there is no plan.
    """
    notes: List[str] = []
    duration = plan.model.duration
    vias = as_via_points(scene.via_times, duration, settings.via_point_std) + request_via_points(
        request, frame, duration, settings.via_point_std, start_ns, notes)
    mean = predict(plan, poses, vias, scene.obstacles, settings)[0][0].mean
    check_position(mean[:, :3], 'plan')
    path = path_msg(mean, plan.phases, duration, start_ns, frame, settings.default_orientation)
    return path, ([('info', f'~/condition: {note}') for note in notes]
                  + [('warning', line) for line in
                     outside_warnings('~/condition', plan.model, poses, vias)]
                  + [('info', f'~/condition: plan of {len(path.poses)} poses through '
                              f'{len(vias)} via-point(s)')])


def via_point_set(msg, plan: Optional[PredictionPlan], scene: Scene, settings: Settings,
                  frame: str, limit: int) -> Tuple[list, List[Line]]:
    """
    Return the TimedPoints of a ~/via_points Path, tried on ``plan`` (or None), and lines to log.

    Stamps by the time rule against the current plan start; without a model
    the times are checked against the longest model there can be.  Raises
    TPProMPError saying why the set cannot be used.
    """
    notes: List[str] = []
    poses, start_ns = scene.of(plan.model.object_names) if plan else (None, None)
    points = timed_points(msg, frame, start_ns, limit, notes)
    vias = as_via_points(points, plan.model.duration if plan else MAX_DURATION_S,
                         settings.via_point_std)
    if plan is not None:
        tried(plan, scene, vias, scene.obstacles, settings, frame)
    return points, ([('info', f'~/via_points: {note}') for note in notes]
                    + [('warning', line) for line in
                       outside_warnings('~/via_points', plan and plan.model, poses, vias)]
                    + [('info', f'~/via_points: {len(msg.poses)} via-point(s)')])


def obstacle_set_tried(msg, kind: str, plan: Optional[PredictionPlan], scene: Scene,
                       settings: Settings, frame: str, limit: int) -> List[Obstacle]:
    """
    Return the Obstacles of an ~/obstacles message (:func:`.inputs.obstacle_set`), tried.

    Tried on ``plan`` with the persistent via-points; ``plan`` None: no model yet, not tried.
    Raises TPProMPError saying why the set cannot be used.
    """
    obstacles = obstacle_set(msg, kind, frame, settings.obstacle_radius, limit)
    if plan is not None:
        vias = as_via_points(scene.via_times, plan.model.duration, settings.via_point_std)
        tried(plan, scene, vias, obstacles, settings, frame)
    return obstacles


def tried(plan: PredictionPlan, scene: Scene, via_points: Sequence[ViaPoint],
          obstacles: Sequence[Obstacle], settings: Settings, frame: str) -> None:
    """
    Predict on the current scene (or :func:`.inputs.probe_scene`) and check every output.

    Raises TPProMPError if that fails.  A model, via-point set or obstacle
    set becomes current only after this succeeded.  No collision-free mode is
    a valid outcome (an empty Path).
    """
    poses, start_ns = scene.of(plan.model.object_names)
    if poses is None:
        poses, start_ns = probe_scene(plan.model), 0
    try:
        modes, _ = predict(plan, poses, via_points, obstacles, settings)
    except InfeasibleObstacleError:
        return
    outputs(modes, plan, start_ns, obstacles, settings, frame)
