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
The predictor's scene and settings: what it predicts from and when; never imports rclpy.

:class:`Scene` holds the last valid pose of every object, the persistent
via-points and obstacles, what was last published and the rate limit, all on
the node clock handed in as integer nanoseconds.  :class:`Settings` are the
predictor's live parameters as one frozen value, built from and checked
against :data:`tp_promp_ros.nodes.parameters.PREDICTOR`.  :func:`read_pose`
checks a serialized object pose.
"""

from collections import deque
from dataclasses import dataclass, replace
import math
import statistics
from typing import Any, Deque, Dict, List, Mapping, Optional, Sequence, Tuple

from msg_adapters.arrays import check_stamps, checked_transform, MessageError
from msg_adapters.cdr import pose_stamped_from_cdr, unit_quaternion
import numpy as np
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.obstacles import AvoidanceConfig, Obstacle

from .pacing import ClockWatch, RateLimit
from .parameters import first_reason, PREDICTOR

#: The parameters applied at once when set at runtime (the rest are read-only or read on use).
TUNABLE = ('pose_timeout', 'min_motion', 'min_rotation', 'max_rate', 'n_points', 'n_ellipsoids',
           'via_point_std', 'default_orientation', 'obstacle_radius', 'observed_motion_threshold',
           'observed_rest_time', 'observed_rate', 'observed_max_speed')
#: Parameter -> field of :class:`AvoidanceConfig`.
AVOIDANCE = {'obstacle_margin': 'margin', 'collision_level': 'level', 'max_sigma': 'max_sigma'}
#: An object's jitter (:meth:`Scene.jitter`): the median of its last JITTER_STEPS steps between
#: poses (m, rad).  An object ends a followed motion only beyond JITTER_MULTIPLE of it (or
#: min_motion / min_rotation, the larger): with Gaussian jitter the offset from the motion's
#: first scene is distributed as one step, and 4 median steps are passed by chance with
#: P = 3e-8 per pose (chi with 3 dof), per object once in about 2000 motions of 30 poses (a
#: median of 20 steps, simulated); 3 would be once in 75.
JITTER_STEPS, JITTER_MULTIPLE = 20, 4.0


class NotReady(TPProMPError):
    """No prediction possible right now (no model, missing or stale poses); the text says which."""


class Waiting(NotReady):
    """Nothing to predict from yet (no model, or an object without a pose): logged as info."""


class BadPose(MessageError):
    """An object pose message that is ignored; ``kind`` keys its throttled warning."""

    def __init__(self, kind: str, text: str) -> None:
        super().__init__(text)
        self.kind = kind


@dataclass(frozen=True)
class Settings:
    """
    The predictor's live parameters (units and ranges: :data:`.parameters.PREDICTOR`).

    Attributes
    ----------
    pose_timeout : float
        Node-clock age (s) up to which an object pose is current.
    min_motion, min_rotation : float
        Motion (m) and turn (rad) of an object that trigger a new prediction.
    max_rate : float
        Most predictions per second of the node clock.
    n_points : int
        Poses per predicted Path.
    n_ellipsoids : int
        Uncertainty ellipsoids per mode.
    via_point_std : float
        Std (m) of ~/via_points, and of ~/condition at tolerance 0.
    default_orientation : array, shape (4,)
        Unit quaternion (x, y, z, w) of the poses of a position-only model.
    obstacle_radius : float
        Radius (m) of a PoseArray obstacle.
    observed_motion_threshold : float
        Distance (m) from its rest at which the observed gripper's motion starts; it rests
        again once it stayed within it for observed_rest_time.
    observed_rest_time : float
        Seconds (of stamps) the observed gripper stays put to be at rest again.
    observed_rate : float
        Most re-estimations from the observed gripper per second of the node clock.
    observed_max_speed : float
        Speed (m/s) between two observed poses above which the newer is a jump, refused (jumps
        agreeing with each other for observed_rest_time start over, :class:`.observed.Follower`).
    avoidance : AvoidanceConfig
        obstacle_margin, collision_level and max_sigma.

    """

    pose_timeout: float
    min_motion: float
    min_rotation: float
    max_rate: float
    n_points: int
    n_ellipsoids: int
    via_point_std: float
    default_orientation: np.ndarray
    obstacle_radius: float
    observed_motion_threshold: float
    observed_rest_time: float
    observed_rate: float
    observed_max_speed: float
    avoidance: AvoidanceConfig

    @classmethod
    def of(cls, values: Mapping[str, Any]) -> 'Settings':
        """Return the Settings of every parameter's value (name -> value); TPProMPError if bad."""
        start = cls(**{n: values[n] for n in TUNABLE}, avoidance=AvoidanceConfig())
        return start.changed(values)

    def changed(self, values: Mapping[str, Any]) -> 'Settings':
        """
        Return these settings with ``values`` (name -> value, any parameters) applied.

        Raises TPProMPError with the reason when a value is out of its range.
        """
        reason = first_reason(PREDICTOR, values)
        if reason:
            raise TPProMPError(reason)
        fields = {n: v for n, v in values.items() if n in TUNABLE}
        if 'default_orientation' in fields:
            fields['default_orientation'] = unit_quaternion(fields['default_orientation'],
                                                            'default_orientation')
        avoidance = {AVOIDANCE[n]: v for n, v in values.items() if n in AVOIDANCE}
        if avoidance:
            fields['avoidance'] = AvoidanceConfig(**{**vars(self.avoidance), **avoidance})
        return replace(self, **fields)

    @property
    def phases(self) -> np.ndarray:
        """Return the phases of a predicted Path: n_points evenly spaced in [0, 1]."""
        return np.linspace(0.0, 1.0, self.n_points)


@dataclass(frozen=True)
class ObjectPose:
    """
    The last valid pose of an object.

    World <- object, its header stamp, node-clock arrival (ns), and the
    position (m) and unit quaternion (x, y, z, w) as float tuples, which
    :func:`moved` compares without numpy.
    """

    transform: RigidTransform
    stamp_ns: int
    received_ns: int
    position: Tuple[float, float, float]
    quaternion: Tuple[float, float, float, float]

    @classmethod
    def of(cls, transform: RigidTransform, quaternion: np.ndarray, stamp_ns: int,
           received_ns: int) -> 'ObjectPose':
        """Return the ObjectPose of ``transform``, its quaternion (4,) as sent (near unit)."""
        unit = quaternion / np.linalg.norm(quaternion)
        return cls(transform, stamp_ns, received_ns, tuple(transform.b.tolist()),
                   tuple(unit.tolist()))


def read_pose(raw: bytes, obj: str, fixed_frame: str, duration: float,
              received_ns: int, transform: bool = False) -> ObjectPose:
    """
    Return the ObjectPose of a serialized PoseStamped of ``obj``; BadPose saying why not.

    ``transform``: a serialized TransformStamped (its translation and rotation) instead.

    The frame must be ``fixed_frame``, the pose finite with a unit quaternion,
    and the Path from its stamp to ``duration`` s later must fit a
    builtin_interfaces/Time.
    """
    try:
        stamp_ns, frame_id, position, quaternion = pose_stamped_from_cdr(raw, obj, transform)
    except MessageError as exc:
        raise BadPose('unreadable', f'{exc}; ignored') from None
    if frame_id != fixed_frame:
        raise BadPose('frame_id', f'{obj}: pose in frame {frame_id!r}, expected fixed_frame '
                                  f'{fixed_frame!r}; ignored')
    try:
        transform = checked_transform(position, quaternion, obj)
    except TPProMPError as exc:
        raise BadPose('invalid', f'{exc}; ignored') from None
    try:
        check_stamps([stamp_ns, stamp_ns + int(duration * 1e9)], f'{obj}: Path from this pose')
    except MessageError as exc:
        raise BadPose('stamp', f'{exc}; ignored') from None
    return ObjectPose.of(transform, quaternion, stamp_ns, received_ns)


def moved(
    poses: Dict[str, ObjectPose],
    published: Optional[Dict[str, ObjectPose]],
    min_motion: float,
    min_rotation: float,
) -> bool:
    """Tell whether any object moved or turned since ``published`` (:func:`change`)."""
    return published is None or change(poses, published, min_motion, min_rotation) is not None


def offset(pose: ObjectPose, before: ObjectPose) -> Tuple[float, float]:
    """
    Return how far (m) and by what angle (rad) ``pose`` is from ``before``.

    The angle of the rotation between the two orientations.  Plain float
    arithmetic: this runs on every pose message.
    """
    dot = abs(sum(a * b for a, b in zip(pose.quaternion, before.quaternion)))
    return math.dist(pose.position, before.position), 2.0 * math.acos(min(dot, 1.0))


def change(
    poses: Dict[str, ObjectPose],
    published: Dict[str, ObjectPose],
    min_motion: float,
    min_rotation: float,
    jitter: Optional[Dict[str, Tuple[float, float]]] = None,
) -> Optional[str]:
    """
    Say how the first object that moved or turned since ``published`` did; None: none did.

    Moved: more than ``min_motion`` m; turned: more than ``min_rotation`` rad; with an
    object's ``jitter`` (:meth:`Scene.jitter`), more than :data:`JITTER_MULTIPLE` times it
    where that is larger.  Said with the thresholds.
    """
    for f, pose in poses.items():
        distance, angle = offset(pose, published[f])
        step, turn = (jitter or {}).get(f, (0.0, 0.0))
        most = max(min_motion, JITTER_MULTIPLE * step)
        most_angle = max(min_rotation, JITTER_MULTIPLE * turn)
        if distance > most or angle > most_angle:
            return (f'{f} moved {distance:.4f} m and turned {angle:.4f} rad, over {most:.4f} m '
                    f'or {most_angle:.4f} rad')
    return None


class Scene:
    """
    What the predictor predicts from, on the node clock (integer ns).

    Attributes
    ----------
    poses : dict of str to ObjectPose
        The last valid pose of each object of the model.
    via_times : list of TimedPoint
        The persistent via-points (s from the plan start).
    obstacles : list of Obstacle
        The obstacles of the last valid ~/obstacles message.
    published : dict of str to ObjectPose or None
        The poses of the last published prediction (None: publish the next one).
    steps : dict of str to deque of (float, float)
        Each object's last :data:`JITTER_STEPS` steps between its poses (m, rad).

    """

    def __init__(self) -> None:
        self.poses: Dict[str, ObjectPose] = {}
        self.steps: Dict[str, Deque[Tuple[float, float]]] = {}
        self.via_times: List[Any] = []
        self.obstacles: List[Obstacle] = []
        self.published: Optional[Dict[str, ObjectPose]] = None
        self.clock_watch = ClockWatch()
        self.rate = RateLimit()  # spaces the published predictions

    def tick(self, now_ns: int) -> int:
        """
        Take a node-clock reading; return how far (ns) the clock went back since the last (0: not).

        After a jump back the poses held count as received now: their age on
        the old time line means nothing on the new one.  So do poses received at
        time 0, before a ``use_sim_time`` node heard its first ``/clock``: the
        replayer's first ticks can reach it after its first poses.
        """
        back = self.clock_watch.back(now_ns)
        if back:
            self.poses = {o: replace(p, received_ns=now_ns) for o, p in self.poses.items()}
        elif now_ns and any(not p.received_ns for p in self.poses.values()):
            self.poses = {o: p if p.received_ns else replace(p, received_ns=now_ns)
                          for o, p in self.poses.items()}
        return back

    def keep(self, objects: Sequence[str]) -> None:
        """Forget the poses of objects not in ``objects`` (those of a new model)."""
        self.poses = {o: p for o, p in self.poses.items() if o in objects}
        self.steps = {o: s for o, s in self.steps.items() if o in objects}

    def take(self, obj: str, pose: ObjectPose) -> None:
        """
        Hold ``pose`` as the last valid pose of ``obj``, its step from the one before kept.

        Not a step of zero: a pose republished unchanged (a bridge re-sending the latest at a
        higher rate) says nothing of the jitter, and would make its median zero.
        """
        if obj in self.poses and (step := offset(pose, self.poses[obj])) != (0.0, 0.0):
            self.steps.setdefault(obj, deque(maxlen=JITTER_STEPS)).append(step)
        self.poses[obj] = pose

    def jitter(self) -> Dict[str, Tuple[float, float]]:
        """
        Return each object's jitter: the median of its last steps between poses (m, rad).

        Measured on the tracker's own stream: a single move is one step among
        :data:`JITTER_STEPS`, and an object republished unchanged has none (no jitter: the
        thresholds alone).  A stream exact between its moves (a simulator's) has only the
        moves as steps, and their size as its jitter: a real tracker's is never exact.
        """
        return {o: (statistics.median(d for d, _ in steps), statistics.median(a for _, a in steps))
                for o, steps in self.steps.items()}

    def of(self, objects: Sequence[str]) -> Tuple[Optional[Dict[str, RigidTransform]],
                                                  Optional[int]]:
        """
        Return (object -> pose, plan start stamp ns): the newest pose stamp starts the plan.

        Before every one of ``objects`` has a pose: (None, None).
        """
        if any(o not in self.poses for o in objects):
            return None, None
        return ({o: self.poses[o].transform for o in objects},
                max(self.poses[o].stamp_ns for o in objects))

    def current(self, objects: Optional[Sequence[str]], now_ns: int,
                pose_timeout: float) -> Tuple[Dict[str, RigidTransform], int]:
        """
        Return :meth:`of` ``objects`` (a model's; None: no model) if every pose is current.

        Raises Waiting (no model, a pose missing) or NotReady (a pose older
        than ``pose_timeout`` s since its arrival) saying why.
        """
        if objects is None:
            raise Waiting('no model loaded')
        missing = [o for o in objects if o not in self.poses]
        if missing:
            raise Waiting(f'no pose yet for {missing}')
        ages = {f: (now_ns - p.received_ns) / 1e9 for f, p in self.poses.items()}
        stale = {f: age for f, age in ages.items() if age > pose_timeout}
        if stale:
            text = ', '.join(f'{f} {age:.2f} s old' for f, age in stale.items())
            raise NotReady(f'stale pose ({text}; pose_timeout {pose_timeout} s)')
        poses, start_ns = self.of(objects)
        return poses, start_ns

    def due(self, objects: Sequence[str], settings: Settings) -> bool:
        """Tell whether an object moved or turned enough since the last published prediction."""
        state = {o: self.poses[o] for o in objects}
        return moved(state, self.published, settings.min_motion, settings.min_rotation)

    def published_at(self, objects: Sequence[str], started_ns: int) -> None:
        """Record a prediction from the current poses of ``objects``, started at ``started_ns``."""
        self.published = {o: self.poses[o] for o in objects}
        self.rate.mark(started_ns)
