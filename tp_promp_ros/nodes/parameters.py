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
The nodes' parameters in one table: unit, range, meaning; ROS-free.

Each :class:`Spec` is the single statement of a parameter's range.  The
nodes turn it into a ``ParameterDescriptor`` (type, ``FloatingPointRange`` /
``IntegerRange``, unit in the description, read-only or not) and check
runtime changes with :meth:`Spec.reason`; :class:`TrainingConfig`'s check
(used without rclpy by the CLI and the tests) reads the same table.
"""

from dataclasses import dataclass
import math
from typing import Any, Mapping, Optional, Sequence, Tuple

from msg_adapters import default_pose_topic
from tp_promp_ros.core.basis import MAX_POLY_ORDER
from tp_promp_ros.core.demos import MAX_COORDINATE_M, MIN_STD_M
from tp_promp_ros.core.frame_sets import FRAME_SETS
from tp_promp_ros.core.limits import MAX_WEIGHTS
from tp_promp_ros.core.obstacles import AvoidanceConfig
from tp_promp_ros.core.preprocess.dtw import METHODS as ALIGNMENTS
from tp_promp_ros.core.preprocess.resample import MAX_SAMPLES

LEARNERS = ('em', 'ridge')
OBSTACLE_TYPES = ('markers', 'poses')
RELIABILITIES = ('reliable', 'best_effort')
OBSERVED_TYPES = ('PoseStamped', 'TransformStamped')


@dataclass(frozen=True)
class Spec:
    """
    One parameter: default, unit ('-' none), meaning, and the values it may take.

    ``low`` / ``high`` bound a number (inclusive, as a ROS range is);
    ``above`` makes the lower bound exclusive (``value > low``), ``below``
    the upper one.  ``choices`` lists the allowed strings.  ``rule`` is the
    wording of the range in error messages, ``read_only`` whether the value is
    fixed at start-up, ``topic`` whether it names a topic the node subscribes to (checked as
    one when declared, empty allowed).
    """

    default: Any
    unit: str
    meaning: str
    low: Optional[float] = None
    high: Optional[float] = None
    above: bool = False
    below: bool = False
    choices: Sequence[str] = ()
    rule: str = ''
    read_only: bool = False
    topic: bool = False

    def reason(self, name: str, value: Any) -> Optional[str]:
        """Why ``value`` is not allowed for parameter ``name``, or None if it is."""
        if self.choices and value not in self.choices:
            return f'{name} must be one of {list(self.choices)}, got {value!r}'
        if self.low is None and self.high is None or self.in_range(value):
            return None
        infinite = isinstance(value, float) and not math.isfinite(value)
        return f'{name} {self.rule or self.range_text()}, got {value}{" (not finite)" * infinite}'

    def in_range(self, value: Any) -> bool:
        """Whether ``value`` is a finite number within the bounds."""
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            return False
        low_ok = self.low is None or (value > self.low if self.above else value >= self.low)
        return low_ok and (
            self.high is None or (value < self.high if self.below else value <= self.high)
        )

    def range_text(self) -> str:
        """Return the range as a rule, e.g. 'must be > 0' or 'must lie in [0, 1)'."""
        if self.low is not None and self.high is not None:
            return (
                f'must lie in {"(" if self.above else "["}{self.low:g}, '
                f'{self.high:g}{")" if self.below else "]"}'
            )
        if self.low is not None:
            return f'must be {">" if self.above else ">="} {self.low:g}'
        return f'must be {"<" if self.below else "<="} {self.high:g}'

    def description(self) -> str:
        """Return the ROS parameter description: meaning, unit and range."""
        allowed = (
            f'one of {list(self.choices)}'
            if self.choices
            else (
                self.range_text().replace('must be ', '').replace('must lie in ', '')
                if self.low is not None or self.high is not None
                else ''
            )
        )
        unit = '' if self.unit == '-' else f' Unit: {self.unit}.'
        return f'{self.meaning}{unit}' + (f' Range: {allowed}.' if allowed else '')


def first_reason(table: Mapping[str, Spec], values: Mapping[str, Any]) -> Optional[str]:
    """Return the first reason any of ``values`` (name -> value) breaks its Spec in ``table``."""
    for name, value in values.items():
        spec = table.get(name)
        reason = spec and spec.reason(name, value)
        if reason:
            return reason
    return None


#: The learner's parameters; the defaults are TrainingConfig's (None here).
LEARNER = {
    'objects': Spec(
        None,
        '-',
        'Object names, in model order; each has a ' 'pose topic object_topics.<object>.',
        read_only=True,
    ),
    'bag_path': Spec(
        None,
        '-',
        'A bag, or a directory of bags (one recording per bag; see ' 'split_recordings).',
    ),
    'model_path': Spec(
        None, '-', 'Model file to write (atomically); fixed at ' 'start.', read_only=True
    ),
    'gripper_topic': Spec(
        None,
        '-',
        'Gripper pose topic in the bags: ' 'geometry_msgs/PoseStamped or TransformStamped.',
    ),
    'motion_threshold': Spec(
        None,
        'm',
        'Distance the gripper moves from its first pose when the '
        'motion starts; object poses are the robust average of their '
        'messages before that.',
        low=0.0,
        above=True,
        rule='must be a positive distance in metres',
    ),
    'sample_rate': Spec(
        None,
        'Hz',
        'The rate the gripper tracker sampled at, for recordings whose stamps are not their '
        'sample times (an export that re-stamped them, a clock coarser than the tracker): '
        'message i of each bag at i / sample_rate s. 0: the header stamps, repeated ones '
        'merged.',
        low=0.0,
        high=1e6,
        rule='must be 0 (the header stamps) or the tracker rate in Hz, at most 1e6',
    ),
    'n_rbf': Spec(
        None,
        '-',
        'Number of Gaussian basis functions; the weight dimension dims x frames x '
        f'(n_rbf + poly_order + 1) must not exceed {MAX_WEIGHTS}.',
        low=1,
        high=MAX_WEIGHTS // 3,
    ),
    'rbf_width': Spec(
        None,
        'phase',
        'Basis width; 0 = the centre spacing.',
        low=0.0,
        rule='must be >= 0 (0 = default)',
    ),
    'poly_order': Spec(
        None, '-', 'Polynomial terms up to z^poly_order (-1 = none).', low=-1, high=MAX_POLY_ORDER
    ),
    'learner': Spec(None, '-', 'Weight-distribution learner.', choices=LEARNERS),
    'orientation': Spec(
        None, '-', 'Learn position + orientation quaternion (7-D) instead of ' 'position only.'
    ),
    'n_components': Spec(
        None,
        '-',
        'Mixture components for multi-modal demos: 1 = one ProMP, '
        '0 = chosen by held-out likelihood (1..4).',
        low=0,
        rule='must be >= 1, or 0 to choose by held-out likelihood',
    ),
    'paired_frames': Spec(
        None,
        '-',
        "Also consider each object pair's frame (o->o2), keeping "
        'per object the tightest frame.',
    ),
    'frames': Spec(
        None,
        '-',
        "Frame set: 'objects' (each object's own frame), 'selected' "
        '(per object its own or a pair frame, the tightest; = paired_frames), '
        "'all' (own and every pair frame).",
        choices=FRAME_SETS,
    ),
    'auto': Spec(
        None,
        '-',
        'Choose frames, n_rbf and preprocessing on or off by '
        'leave-one-demo-out error on the demos (3 or more); false: use frames, n_rbf '
        'and preprocess as set.',
    ),
    'auto_margin': Spec(
        None,
        'standard errors',
        'With auto: take the simplest candidate whose mean held-out error is within this '
        'many paired standard errors of the lowest (0: the lowest mean).',
        low=0.0,
    ),
    'calibrate_observation': Spec(
        None,
        '-',
        'Choose how far the predictor trusts an observed motion (observed_topic) by '
        'leave-one-demo-out on the demos (3 or more), stored in the model file; false: the '
        'uncalibrated trust.',
    ),
    'preprocess': Spec(
        None,
        '-',
        'Preprocess the recordings (crop to the motion or split at '
        'rests, resample, remove 3-sigma outliers, align) and log the report; '
        'false: one demo per bag as recorded.',
    ),
    'split_recordings': Spec(
        None,
        '-',
        "With preprocess: split each bag at the gripper's rests "
        "into demos '<bag>/0', '<bag>/1', ...; a piece under 5 samples is dropped alone, with "
        'the reason.',
    ),
    'resample_dt': Spec(
        None,
        's',
        'With preprocess: common time step of the demos (paper: 0.08); a demo of more than '
        f'{MAX_SAMPLES} samples at this step is dropped with the reason.',
        low=0.0,
        above=True,
        rule='must be a positive time step in seconds',
    ),
    'alignment': Spec(
        None,
        '-',
        "With preprocess: 'dtw' (time-warp onto the median-duration "
        "demo) or 'normalize' (no warping).",
        choices=tuple(ALIGNMENTS),
    ),
    'outlier_sigma': Spec(
        None,
        'sigma',
        'With preprocess: remove demos whose start or end point is '
        'more than this many standard deviations off, repeatedly; 0 = keep '
        'all.',
        low=0.0,
        rule='must be >= 0 standard deviations (0 = off)',
    ),
    'speed_threshold': Spec(
        None,
        'm/s',
        'With preprocess: a motion must '
        'exceed this gripper speed and lasts while above half of it.',
        low=0.0,
        above=True,
        rule='must be a positive speed in m/s',
    ),
    'min_demos': Spec(
        None,
        'demos',
        'Fewest demos to train on after reading and preprocessing; '
        'fewer: ERROR, model file kept.',
        low=2,
    ),
    'max_demos': Spec(
        None,
        'demos',
        'Most demos to train on, read from the bags (auto validates every candidate on them: '
        'about 7 - 11 s for 50 demos on 2 cores); more: ERROR, training refused, model file '
        'kept.',
        low=2,
        high=1000,
    ),
    'training_workers': Spec(
        None,
        'processes',
        'With auto: processes the validation fits in where they repay starting them (past 10 '
        'demos, or when the first fit says the first round takes over 1 s), at a lower '
        'priority (nice +10) so the predictor keeps its cores; 0: one per core the learner '
        'may use, 1: in the learner process.',
        low=0,
        high=256,
    ),
    'outlier_min_set': Spec(
        None,
        'demos',
        'With preprocess: outlier removal runs only on at least ' 'this many demos.',
        low=3,
        rule='must be >= 3 demos',
    ),
    'outlier_max_fraction': Spec(
        None,
        '-',
        'With preprocess: at most this fraction of the demos ' 'is removed as outliers.',
        low=0.0,
        high=1.0,
        below=True,
    ),
}

_AVOID = AvoidanceConfig()

# -- the predictor's work budget --------------------------------------------------------------
#: One prediction (streamed or ~/condition) may take this long (s): a 30 Hz pose stream is then
#: served with time to spare on two cores, and a ~/condition call waits at most this per request
#: queued before it.
PREDICTION_BUDGET_S = 0.05
#: The prediction plan (``model.at_phases``) is built once per model and n_points, at a load or an
#: n_points change, and may take this long (s): the node serves nothing else meanwhile.
PLAN_BUDGET_S = 0.5
#: Measured costs: bench/bench_prediction_budget.py, two runs on this 2-core machine under load
#: 3-9 from other jobs (min of 3 and 5 calls, one BLAS thread; pick-and-place 3-D and pouring 7-D
#: models of 150-1248 weights per component, 1-2 components, 23-400 points, 2 and 22
#: via-points).  Each coefficient is taken so that every measured row lies under its estimate,
#: so the estimates err long.
#: Per Path pose, whatever the model: building and sending Path, PoseArray and markers (end to
#: end, pose in -> Path out, 10000 poses: 37-41 ms).
SECONDS_PER_POINT = 5e-6
#: Per prediction, whatever its size: the scene's frames, the modes, the Python around them
#: (0.05-0.6 ms at 23 poses).
SECONDS_PER_PREDICTION = 1e-3
#: Plan build, per Path pose (0.12-0.13 ms at 23 poses and 150 weights: 3-6 us a pose).
PLAN_SECONDS_PER_POINT = 5e-6
#: Plan build, per Path pose and squared weights of each component (measured 1.3e-11 - 4.8e-11:
#: 1.3-2.3 ms at 100 poses, 700 weights; 18 ms at 400 poses, 2 x 700; 21-29 ms at 400 poses,
#: 1248 weights).
PLAN_SECONDS_PER_POINT_WEIGHT2 = 1e-10
#: Prediction with the plan, per Path pose and weight of each component: the map to the world
#: and the fusion (0.66-0.74 ms at 100 poses, 700 weights; 6.6 ms at 400 poses, 2 x 700).
SECONDS_PER_POINT_WEIGHT = 1.5e-8
#: Per via-point and squared weights of each component: conditioning the weights; and per
#: via-point, Path pose and weight of each component: the conditioned plan's marginals (22
#: via-points, 700 weights: 25-27 ms at 23-100 poses, 35-47 ms at 400; 2 x 700: 41 ms at 23
#: poses, 42-57 ms at 100, 129 ms at 400; 1248 weights: 28 ms at 23-100 poses).
SECONDS_PER_VIA_WEIGHT2 = 2e-9
SECONDS_PER_VIA_POINT_WEIGHT = 1e-8
#: Per via-point cubed: solving the conditioning system (200 via-points in the core: 19.7-25.9 ms
#: at 72-264 weights).
SECONDS_PER_VIA3 = 3.5e-9
#: Per via-point, in the node: building and checking its ViaPoint.
SECONDS_PER_VIA = 4e-4
#: ~/condition adds its start and goal to the persistent via-points.
CONDITION_VIA_POINTS = 2
#: Fewest weights a model has (one basis function, 3-D, one frame): the static ranges below are
#: what such a model can do within the budget; a larger model is checked when it is loaded.
MIN_WEIGHTS = 3


def component_weights(model) -> Tuple[int, ...]:
    """Return the weight count of each mixture component of ``model`` (a TPProMP)."""
    return tuple(c.n_weights for c in model.components)


def plan_seconds(n_points: int, weights: Sequence[int]) -> float:
    """
    Return the estimated time (s) of building a model's prediction plan at ``n_points`` phases.

    ``weights`` are the components' weight counts W_c: ``n_points (PLAN_SECONDS_PER_POINT
    + PLAN_SECONDS_PER_POINT_WEIGHT2 sum_c W_c^2)``, each component's marginals at every phase.
    """
    return n_points * (PLAN_SECONDS_PER_POINT
                       + PLAN_SECONDS_PER_POINT_WEIGHT2 * sum(w ** 2 for w in weights))


def prediction_seconds(n_points: int, weights: Sequence[int], n_via: int) -> float:
    """
    Return the estimated time (s) of one prediction with the plan built.

    ``n_points`` phases of a model whose components have ``weights`` W_c, conditioned on
    ``n_via`` via-points: ``SECONDS_PER_PREDICTION
    + n_points (SECONDS_PER_POINT + SECONDS_PER_POINT_WEIGHT sum W_c)
    + n_via (SECONDS_PER_VIA + SECONDS_PER_VIA3 n_via^2
    + sum_c (SECONDS_PER_VIA_WEIGHT2 W_c^2 + SECONDS_PER_VIA_POINT_WEIGHT n_points W_c))``.
    The coefficients are an upper envelope of the measured costs, so the estimate errs long.
    """
    via = sum(SECONDS_PER_VIA_WEIGHT2 * w ** 2 + SECONDS_PER_VIA_POINT_WEIGHT * n_points * w
              for w in weights)
    return (SECONDS_PER_PREDICTION
            + n_points * (SECONDS_PER_POINT + SECONDS_PER_POINT_WEIGHT * sum(weights))
            + n_via * (SECONDS_PER_VIA + SECONDS_PER_VIA3 * n_via ** 2 + via))


def over_budget(n_points: int, weights: Sequence[int], max_via_points: int) -> Optional[str]:
    """
    Say why a model with these sizes would exceed the budgets, or None if not.

    The plan build must fit PLAN_BUDGET_S; a prediction, in the worst case a ~/condition call on
    top of ``max_via_points`` persistent via-points, PREDICTION_BUDGET_S.
    """
    n_via = max_via_points + CONDITION_VIA_POINTS
    size = f'n_points {n_points} x {"+".join(map(str, weights))} model weights'
    build = plan_seconds(n_points, weights)
    if build > PLAN_BUDGET_S:
        return (f'{size}: building the prediction plan would take about {1e3 * build:.0f} ms, '
                f'over the {1e3 * PLAN_BUDGET_S:.0f} ms budget')
    seconds = prediction_seconds(n_points, weights, n_via)
    if seconds > PREDICTION_BUDGET_S:
        return (f'{size} with up to {n_via} via-points would take about {1e3 * seconds:.0f} ms '
                f'per prediction, over the {1e3 * PREDICTION_BUDGET_S:.0f} ms budget')
    return None


#: Obstacle sizes (radius, margin; m) and weight moves (sigma) beyond these push the avoiding
#: pseudo-observations out of the core's coordinate range (MAX_COORDINATE_M), so every prediction
#: with an obstacle would fail; within them the worst outcome is no collision-free mode (an empty
#: Path, as documented).
MAX_AVOIDANCE_M = 1e3
MAX_AVOIDANCE_SIGMA = 1e3
#: The avoidance runs up to AvoidanceConfig.max_iter (25) rounds of conditioning whatever the
#: model; measured worst per prediction: 2 ms with 8 obstacles on a 72-weight model, 2.6-103 ms
#: (geometry dependent) on 150 weights, 24-47 ms with 16.  The cap stays at 16: more obstacles
#: than that cannot be kept within the budget by this node (the rounds are the core's).
MAX_OBSTACLES = 16
#: The largest n_points and max_via_points within the budget, for the smallest model.
MAX_POINTS = int(min(
    (PREDICTION_BUDGET_S - SECONDS_PER_PREDICTION)
    / (SECONDS_PER_POINT + SECONDS_PER_POINT_WEIGHT * MIN_WEIGHTS),
    PLAN_BUDGET_S / plan_seconds(1, [MIN_WEIGHTS]),
))
MAX_VIA_POINTS = max(
    v for v in range(10000)
    if prediction_seconds(2, [MIN_WEIGHTS], v + CONDITION_VIA_POINTS) <= PREDICTION_BUDGET_S
)

PREDICTOR = {
    'model_path': Spec(
        '',
        '-',
        'Model file to load at start and on ~/reload (inside model_dir; '
        'a relative path is taken in model_dir, or with model_dir empty in the working '
        'directory at start); set by model_topic.',
    ),
    'model_dir': Spec(
        '',
        '-',
        'The only directory models are loaded from (model_path, '
        '~/reload, model_topic); empty: the directory of model_path, which must then not be '
        'writable by every user (world-writable or sticky, like /tmp): the node exits.',
        read_only=True,
    ),
    'model_topic': Spec(
        '/learner_node/model',
        '-',
        'std_msgs/String topic (latched) announcing ' 'a new model file to load.',
        read_only=True,
        topic=True,
    ),
    'fixed_frame': Spec(
        'world',
        '-',
        'frame_id every object pose must have; the frame of all ' 'outputs.',
        read_only=True,
    ),
    'pose_qos_depth': Spec(
        10, 'messages', 'History depth of the object pose subscriptions.', low=1, read_only=True
    ),
    'pose_qos_reliability': Spec(
        'reliable',
        '-',
        'Reliability of the object pose '
        'subscriptions (best_effort for a best-effort publisher).',
        choices=RELIABILITIES,
        read_only=True,
    ),
    'pose_timeout': Spec(
        1.0,
        's',
        'Node-clock age (now - arrival) up to which an object pose ' 'counts as current.',
        low=0.0,
        above=True,
    ),
    'min_motion': Spec(
        0.001, 'm', 'Distance an object must move to trigger a new prediction, and to end an '
        'observed motion with 4x its jitter too.', low=0.0
    ),
    'min_rotation': Spec(
        0.01,
        'rad',
        'Angle an object must turn to trigger a new prediction, and to end an observed motion '
        'with 4x its jitter too.',
        low=0.0,
        high=math.pi,
    ),
    # >= 1 mHz: a change held back waits up to 1 / max_rate, a timer rclpy can make (int64 ns).
    'max_rate': Spec(
        50.0,
        'Hz',
        'At most this many predictions per second of the node clock.',
        low=1e-3,
    ),
    'n_points': Spec(
        100,
        'poses',
        'Poses per predicted Path, evenly spaced in phase; with the model and '
        'max_via_points within the prediction budget (PREDICTION_BUDGET_S).',
        low=2,
        high=MAX_POINTS,
    ),
    'n_ellipsoids': Spec(
        10, 'markers', 'Uncertainty ellipsoids per mode on ~/uncertainty.', low=0, high=1000
    ),
    'via_point_std': Spec(
        0.01,
        'm',
        'Via-point std for ~/via_points, and for ~/condition when ' 'tolerance is 0.',
        low=MIN_STD_M,
        high=MAX_COORDINATE_M,
    ),
    'default_orientation': Spec(
        [0.0, 0.0, 0.0, 1.0],
        'quaternion',
        'Orientation [x, y, z, w] ' 'of Path poses when the model is position-only (unit norm).',
    ),
    'obstacles_type': Spec(
        'markers',
        '-',
        "Message type of ~/obstacles: 'markers' (MarkerArray "
        "of spheres) or 'poses' (PoseArray, radius obstacle_radius).",
        choices=OBSTACLE_TYPES,
        read_only=True,
    ),
    'obstacle_radius': Spec(
        0.05,
        'm',
        'Radius of each PoseArray obstacle (from the next ' '~/obstacles message on).',
        low=MIN_STD_M,
        high=MAX_AVOIDANCE_M,
    ),
    'obstacle_margin': Spec(
        _AVOID.margin,
        'm',
        'Clearance the predicted mean keeps from every ' 'obstacle.',
        low=0.0,
        high=MAX_AVOIDANCE_M,
    ),
    'collision_level': Spec(
        _AVOID.level,
        'probability',
        'Largest accepted per-phase probability ' 'of entering an obstacle.',
        low=0.0,
        high=0.5,
        above=True,
        below=True,
    ),
    'max_sigma': Spec(
        _AVOID.max_sigma,
        'sigma',
        'Largest accepted move of the weights, in learned ' 'standard deviations (Mahalanobis).',
        low=0.0,
        above=True,
        high=MAX_AVOIDANCE_SIGMA,
    ),
    'max_via_points': Spec(
        20,
        'via-points',
        'Most via-points a ~/via_points message may carry; more is rejected; '
        'bounds the work of a prediction, so fixed at start.',
        low=0,
        high=MAX_VIA_POINTS,
        read_only=True,
    ),
    'max_obstacles': Spec(
        8,
        'obstacles',
        'Most obstacles a ~/obstacles message may carry; more is rejected; '
        'bounds the work of a prediction, so fixed at start.',
        low=0,
        high=MAX_OBSTACLES,
        read_only=True,
    ),
    'observed_topic': Spec(
        '',
        '-',
        'geometry_msgs/PoseStamped topic of the observed gripper (in fixed_frame): while it '
        'moves, ~/path is the rest of the motion conditioned on what was seen and ~/progress '
        'its phase, duration and mode weights; empty: off (the scene alone).',
        read_only=True,
        topic=True,
    ),
    'observed_type': Spec(
        'PoseStamped',
        '-',
        'Message type of observed_topic: geometry_msgs PoseStamped or TransformStamped (its '
        'translation and rotation).',
        choices=OBSERVED_TYPES,
        read_only=True,
    ),
    'observed_motion_threshold': Spec(
        0.01,
        'm',
        'The observed gripper moves once this far from where it rests (the median of its poses '
        'of the last observed_rest_time; the motion timed from its last pose within half of it '
        "of the oldest of them, at the model's onset), and rests again once within it of one "
        'position for observed_rest_time.',
        low=0.0,
        above=True,
        high=MAX_COORDINATE_M,
    ),
    'observed_rest_time': Spec(
        1.0, 's', 'Time (of stamps) the observed gripper stays put to be at rest again (and '
        'before a motion left under way is followed anew); longer than the pauses within a '
        'motion (up to 0.64 s in the realistic recordings).',
        low=0.0, above=True, high=3600.0,
    ),
    'observed_rate': Spec(
        10.0,
        'Hz',
        'At most this many re-estimations from the observed gripper per second of the node '
        'clock (and at most half the node time: each waits twice the cost of the one before).',
        low=1e-3,
    ),
    'observed_max_speed': Spec(
        5.0,
        'm/s',
        'An observed gripper pose reached from the previous one faster than this is a jump, '
        'refused; jumps that agree with each other for observed_rest_time start over there.',
        low=0.0,
        above=True,
    ),
    'condition_queue_depth': Spec(
        100,
        'requests',
        '~/condition requests queued while one is ' 'served; a larger burst loses requests.',
        low=1,
        high=100000,
        read_only=True,
    ),
}


def pose_topic(obj: str) -> Spec:
    """Return the Spec of the predictor's pose_topics.<obj> (declared for a model's objects)."""
    return Spec(default_pose_topic(obj), '-', f'PoseStamped topic of object {obj}.',
                read_only=True, topic=True)
