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
Synthetic pouring, shooting and sweeping demos, with ground truth.

After the TP-ProMP paper, sec. II-E and IV.

World: REP 103 (x forward, y left, z up), metres, seconds, quaternions
(x, y, z, w).  Objects lie on the table at z = 0.  Each demo is a chain of
keyframes, each fixed in one object's frame (or in a frame built from two
objects), joined by minimum-jerk segments; per demo the keyframes are
jittered (~1 cm), the knot times jittered, the duration drawn and the
progress time-warped, and ~1 mm (and, for poses, ~0.9 degree) sensor noise is
added, exactly as in the pick-and-place generator of :mod:`.synthetic`,
whose helpers these tasks share.

pouring   frames 'pitcher' (random position, yaw: handle towards the robot
          +-60 deg) and 'cup' (random position, yaw +-30 deg).  7-D gripper
          pose.  Grasp the pitcher's handle (grasp pose fixed in the pitcher
          frame), carry it to the left (mode 0: +y in the cup frame) or the
          right (mode 1: -y) of the cup at pouring height, spout turned
          towards the cup, tilt it 90-110 deg about the pitcher's own y axis
          (which tips the spout down towards the cup), hold, untilt, put the
          pitcher back near its start and retreat.
shooting  frames 'puck' (random position, random yaw: a puck is round, its
          frame's axes carry nothing) and 'net' (fixed at the end of the
          table).  3-D stick position.  From a start fixed relative to the
          net, go behind the puck on the net->puck line extended, pause to
          aim, strike in a straight stroke through the puck towards the net,
          follow through and lift.  The stroke direction depends on both
          objects: only a frame built from the pair puck->net holds it.
sweeping  frames 'item' (random position and yaw) and 'dustpan' (random
          position; random yaw such that its opening, the frame's +x axis,
          faces the item within +-50 deg).  3-D broom position.  From above
          the item, go behind it on the dustpan->item line extended, pause,
          sweep in a straight line through the item into the dustpan, lift.
          :func:`rotate_scene` is the paper's augmentation: the whole scene
          and demo rotated about the dustpan's vertical axis.

:func:`task_split` gives train / test splits in the style of
:func:`.synthetic.extrapolation_split_with_truth`.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.frames import quat_multiply
from tp_promp_ros.core.frames import RigidTransform

from .synthetic import frame_yaw
from .synthetic import jitter_knots
from .synthetic import keyframe_path
from .synthetic import make_rng
from .synthetic import sample_timing
from .synthetic import SceneConfig
from .synthetic import synthetic_demo
from .synthetic import SyntheticDemo
from .synthetic import table_points
from .synthetic import yaw_transform

TASKS = ('pouring', 'shooting', 'sweeping')
#: Mode labels of the pouring task.
POUR_LEFT, POUR_RIGHT = 0, 1
_Z = np.array([0.0, 0.0, 1.0])


# -- shared motion helpers -------------------------------------------------------------------

def axis_quat(axis, angle):
    """
    Return unit quaternions (..., 4) (x, y, z, w) of rotations about an axis.

    The rotations are by ``angle`` (rad, any shape) about a unit ``axis`` (3,).
    """
    angle = np.asarray(angle, dtype=float)[..., None]
    return np.concatenate(
        [np.sin(0.5 * angle) * np.asarray(axis, dtype=float),
         np.cos(0.5 * angle)], axis=-1)


def wrap_angle(a):
    """Return angle(s) wrapped to [-pi, pi) (rad)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi


def _jitter(rng, std, n=3):
    return rng.normal(0.0, std, n)


def _xy_direction(a, b):
    """Return unit horizontal vector (3,) from point a to point b."""
    d = np.array([b[0] - a[0], b[1] - a[1], 0.0])
    return d / np.linalg.norm(d)


def _generate(scene, demo, n_demos, seed, region, config, modes=None):
    rng = make_rng(seed)
    out = []
    for i in range(n_demos):
        frames = scene(rng, region, config)
        kw = {} if modes is None else {'mode': int(modes[i])}
        out.append(demo(rng, frames, f'demo_{i}', config, **kw))
    return out


# -- pouring ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class PouringConfig(SceneConfig):
    """
    Constants of the pouring task.

    Positions in metres, angles in degrees unless noted (rad for yaw ranges).
    """

    duration: tuple = (6.0, 8.5)
    min_separation: float = 0.25
    #: Yaw ranges (rad) of the pitcher (its +x = spout; 0 = handle towards the robot) and of the
    #: cup.
    pitcher_yaw: tuple = (-np.pi / 3, np.pi / 3)
    cup_yaw: tuple = (-np.pi / 6, np.pi / 6)
    #: Grasp on the handle, in the pitcher frame: position and orientation (x, y, z, w); the
    #: default
    #: orientation turns the gripper's approach axis (z) onto the pitcher's +x.
    grasp_position: tuple = (-0.07, 0.0, 0.09)
    grasp_quaternion: tuple = (0.0, np.sqrt(0.5), 0.0, np.sqrt(0.5))
    #: Pre-grasp (and retreat) offset from the grasp, in the pitcher frame.
    pregrasp_offset: tuple = (-0.08, 0.0, 0.06)
    #: Gripper position while pouring from the left, in the cup frame (y negated for the right).
    pour_offset: tuple = (0.0, 0.16, 0.22)
    #: While tilting the gripper moves this far towards the cup and half of it down.
    pour_lean: float = 0.02
    #: Tilt at the start of the pour, uniform, and its extra increase until the end of the hold.
    tilt_deg: tuple = (90.0, 105.0)
    tilt_extra_deg: tuple = (0.0, 5.0)
    #: Arc height added to both carry segments.
    carry_lift: float = 0.06
    #: Per-demo jitter (std): keyframe positions, grasp on the handle, pour yaw (deg);
    #: where the pitcher is put back (position, yaw in deg).
    position_jitter: float = 0.01
    grasp_jitter: float = 0.004
    yaw_jitter_deg: float = 3.0
    place_jitter: float = 0.01
    place_yaw_jitter_deg: float = 5.0
    #: Progress at: pre-grasp, grasp, pour start, tilted, hold end, untilted, put back, retreated.
    knots: tuple = (0.0, 0.10, 0.30, 0.42, 0.58, 0.68, 0.88, 1.0)
    knot_jitter: float = 0.015


POURING = PouringConfig()


def pouring_scene(rng, region='any', config=POURING):
    """
    Return frame poses {'pitcher', 'cup'} of one pouring scene in ``region``.

    See :func:`.synthetic.in_region`.
    """
    rng = make_rng(rng)
    p, c = table_points(rng, 2, region, config)
    return {'pitcher': yaw_transform(p[0], p[1], rng.uniform(*config.pitcher_yaw), name='pitcher'),
            'cup': yaw_transform(c[0], c[1], rng.uniform(*config.cup_yaw), name='cup')}


def pour_side(mode):
    """
    Return +1 for pouring from the left of the cup (mode 0, +y in the cup frame).

    -1 from the right (mode 1).
    """
    if mode not in (POUR_LEFT, POUR_RIGHT):
        raise ValueError(
            f'pouring mode must be {POUR_LEFT} (left) or {POUR_RIGHT} (right), got {mode!r}')
    return 1.0 if mode == POUR_LEFT else -1.0


def pouring_demo(rng, frames, name='demo', config=POURING, mode=None):
    """
    One pouring demo (7-D) in the scene ``frames``.

    Mode 0 pours from the left of the cup, 1 from the right, None draws it (50/50).  Returns a
    :class:`.synthetic.SyntheticDemo` with its mode.
    """
    rng = make_rng(rng)
    mode = int(rng.integers(2)) if mode is None else mode
    side = pour_side(mode)
    pitcher, cup = frames['pitcher'], frames['cup']
    grasp = np.asarray(config.grasp_position) + _jitter(rng, config.grasp_jitter)
    pre = grasp + np.asarray(config.pregrasp_offset) + _jitter(rng, config.position_jitter)
    pour = np.asarray(config.pour_offset) * [1.0, side, 1.0] + _jitter(rng, config.position_jitter)
    lean = config.pour_lean * np.array([0.0, -side, -0.5])
    psi0 = frame_yaw(pitcher)
    psi_pour = psi0 + wrap_angle(frame_yaw(cup) - side * np.pi / 2
                                 + np.radians(rng.normal(0.0, config.yaw_jitter_deg)) - psi0)
    tilt = np.radians(rng.uniform(*config.tilt_deg))
    tilt_end = tilt + np.radians(rng.uniform(*config.tilt_extra_deg))
    put_back = pitcher @ yaw_transform(*_jitter(rng, config.place_jitter, 2),
                                       np.radians(rng.normal(0.0, config.place_yaw_jitter_deg)))
    retreat = grasp + np.asarray(config.pregrasp_offset) + _jitter(rng, config.position_jitter)
    tilted = cup.to_world(pour + lean)
    positions = [pitcher.to_world(pre), pitcher.to_world(grasp), cup.to_world(pour), tilted,
                 tilted + _jitter(rng, 0.2 * config.position_jitter), cup.to_world(pour),
                 put_back.to_world(grasp), put_back.to_world(retreat)]
    psi_back = psi0 + wrap_angle(frame_yaw(put_back) - psi0)
    yaws = [psi0, psi0, psi_pour, psi_pour, psi_pour, psi_pour, psi_back, psi_back]
    tilts = [0.0, 0.0, 0.0, tilt, tilt_end, 0.0, 0.0, 0.0]
    lift = [0.0, config.carry_lift, 0.0, 0.0, 0.0, config.carry_lift, 0.0]
    knots = jitter_knots(rng, config.knots, config.knot_jitter)
    times, s = sample_timing(rng, config)
    position = keyframe_path(s, knots, positions, lift)
    # pitcher orientation Rz(yaw) Ry(tilt): the tilt about the pitcher's own y tips its spout (+x)
    # down
    q = quat_multiply(quat_multiply(axis_quat(_Z, keyframe_path(s, knots, yaws)),
                                    axis_quat([0.0, 1.0, 0.0], keyframe_path(s, knots, tilts))),
                      np.asarray(config.grasp_quaternion))
    return synthetic_demo(rng, times, np.concatenate([position, q], axis=1), frames, name, config,
                          mode)


def pouring_with_truth(n_demos, seed=0, region='any', config=POURING, modes=None):
    """
    ``n_demos`` pouring :class:`.synthetic.SyntheticDemo` s, each in a fresh scene, named 'demo_i'.

    modes: the mode of each demo; by default balanced, n // 2 of each in random order (odd n:
    one extra at random).
    """
    rng = make_rng(seed)
    if modes is None:
        modes = (rng.permutation(n_demos) + rng.integers(2)) % 2
    if len(modes) != n_demos:
        raise ValueError(f'{len(modes)} modes for {n_demos} demos')
    return _generate(pouring_scene, pouring_demo, n_demos, rng, region, config, modes)


# -- shooting --------------------------------------------------------------------------------

@dataclass(frozen=True)
class ShootingConfig(SceneConfig):
    """Constants of the shooting task (metres)."""

    table_y: tuple = (-0.35, 0.35)
    duration: tuple = (3.0, 4.5)
    #: The net: fixed at the far end of the table, identity orientation.
    net_position: tuple = (1.30, 0.0, 0.0)
    #: Start position in the net frame (fixed in the world, since the net is) and its per-demo
    #: jitter (std).
    start_offset: tuple = (-1.0, 0.0, 0.25)
    start_jitter: float = 0.01
    #: Aiming point this far behind the puck, stroke end this far past it (uniform, along
    #: puck->net).
    back_distance: tuple = (0.13, 0.17)
    follow_distance: tuple = (0.12, 0.20)
    #: Height of the stick tip during the stroke; approach from this high above the aiming point;
    #: final lift.
    stroke_height: float = 0.015
    approach_height: float = 0.08
    end_lift: float = 0.05
    #: Std of the aiming error across the stroke line at its two ends.
    aim_jitter: float = 0.003
    #: Progress at: start, above the aim point, aim point, end of the aiming pause, stroke end,
    #: lifted.
    knots: tuple = (0.0, 0.35, 0.45, 0.58, 0.78, 1.0)
    knot_jitter: float = 0.015


SHOOTING = ShootingConfig()


def shooting_scene(rng, region='any', config=SHOOTING):
    """
    Return frame poses {'puck', 'net'} of one shooting scene.

    'puck' at a random position in ``region`` with a random yaw, 'net' fixed.
    """
    rng = make_rng(rng)
    (p,) = table_points(rng, 1, region, config)
    return {'puck': yaw_transform(p[0], p[1], rng.uniform(-np.pi, np.pi), name='puck'),
            'net': RigidTransform(None, config.net_position, name='net')}


def stroke_keyframes(rng, origin, target, back, past, height, aim_jitter):
    """
    Aim point and stroke end (3,) on the horizontal line origin -> target.

    ``back`` before and ``past`` beyond ``origin`` (m) at ``height``, each moved across the line by
    N(0, aim_jitter^2).
    """
    u = _xy_direction(origin, target)
    n = np.cross(_Z, u)
    base = np.array([origin[0], origin[1], height])
    return (base - back * u + rng.normal(0.0, aim_jitter) * n,
            base + past * u + rng.normal(0.0, aim_jitter) * n)


def shooting_demo(rng, frames, name='demo', config=SHOOTING):
    """
    One shooting demo (3-D stick-tip positions) in the scene ``frames``.

    As a :class:`.synthetic.SyntheticDemo`.
    """
    rng = make_rng(rng)
    puck, net = frames['puck'], frames['net']
    start = net.to_world(np.asarray(config.start_offset) + _jitter(rng, config.start_jitter))
    aim, end = stroke_keyframes(rng, puck.b, net.b, rng.uniform(*config.back_distance),
                                rng.uniform(*config.follow_distance), config.stroke_height,
                                config.aim_jitter)
    positions = [
        start, aim + config.approach_height * _Z, aim, aim, end, end + config.end_lift * _Z
    ]
    knots = jitter_knots(rng, config.knots, config.knot_jitter)
    times, s = sample_timing(rng, config)
    return synthetic_demo(rng, times, keyframe_path(s, knots, positions), frames, name, config)


def shooting_with_truth(n_demos, seed=0, region='any', config=SHOOTING):
    """
    ``n_demos`` shooting :class:`.synthetic.SyntheticDemo` s.

    Each with a fresh puck position, named 'demo_i'.
    """
    return _generate(shooting_scene, shooting_demo, n_demos, seed, region, config)


# -- sweeping --------------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepingConfig(SceneConfig):
    """Constants of the sweeping task (metres; the cone in degrees)."""

    duration: tuple = (4.0, 6.0)
    #: Item distance from the dustpan (uniform) and largest angle off the dustpan's opening axis
    #: (+x).
    item_distance: tuple = (0.20, 0.40)
    item_cone_deg: float = 50.0
    #: Dustpan footprint in its frame: x in [-pan_depth, 0] behind the opening at x = 0, |y| <=
    #: pan_width / 2.
    pan_depth: float = 0.12
    pan_width: float = 0.16
    #: Start this high above the item, with this jitter (std, per axis).
    hover_height: float = 0.15
    start_jitter: float = 0.02
    #: Sweep from this far behind the item to this far inside the dustpan (uniform, along
    #: item->dustpan).
    back_distance: tuple = (0.06, 0.08)
    end_depth: tuple = (0.02, 0.05)
    #: Broom height while sweeping, approach height above the start of the sweep, final lift.
    sweep_height: float = 0.01
    approach_height: float = 0.08
    end_lift: float = 0.08
    #: Std of the broom's offset across the sweep line at its two ends.
    aim_jitter: float = 0.003
    #: Progress at: start, above the sweep start, sweep start, end of the pause, sweep end, lifted.
    knots: tuple = (0.0, 0.25, 0.38, 0.48, 0.82, 1.0)
    knot_jitter: float = 0.015


SWEEPING = SweepingConfig()


def sweeping_scene(rng, region='any', config=SWEEPING):
    """
    Frame poses {'item', 'dustpan'} of one sweeping scene.

    Both in ``region``, the dustpan's +x (its opening) within +-item_cone_deg of the direction to
    the item, item_distance apart.
    """
    rng = make_rng(rng)
    near, far = config.item_distance
    item, pan = table_points(rng, 2, region, config, min_separation=near,
                             accept=lambda p: np.linalg.norm(p[0] - p[1]) <= far)
    bearing = np.arctan2(item[1] - pan[1], item[0] - pan[0])
    cone = np.radians(config.item_cone_deg)
    return {
        'item': yaw_transform(item[0], item[1], rng.uniform(-np.pi, np.pi), name='item'),
        'dustpan': yaw_transform(pan[0], pan[1], wrap_angle(bearing - rng.uniform(-cone, cone)),
                                 name='dustpan')
    }


def sweeping_demo(rng, frames, name='demo', config=SWEEPING):
    """
    One sweeping demo (3-D broom positions) in the scene ``frames``.

    As a :class:`.synthetic.SyntheticDemo`.
    """
    rng = make_rng(rng)
    item, pan = frames['item'], frames['dustpan']
    start = item.b + config.hover_height * _Z + _jitter(rng, config.start_jitter)
    back = rng.uniform(*config.back_distance)
    aim, end = stroke_keyframes(rng, item.b, pan.b, back,
                                np.linalg.norm(pan.b - item.b) + rng.uniform(*config.end_depth),
                                config.sweep_height, config.aim_jitter)
    positions = [
        start, aim + config.approach_height * _Z, aim, aim, end, end + config.end_lift * _Z
    ]
    knots = jitter_knots(rng, config.knots, config.knot_jitter)
    times, s = sample_timing(rng, config)
    return synthetic_demo(rng, times, keyframe_path(s, knots, positions), frames, name, config)


def rotate_scene(sd, angle, pivot='dustpan', name=None):
    """
    Rotate the demo, its truth and every frame by ``angle`` (rad) about a vertical axis.

    The axis goes through frame ``pivot``'s origin (the paper's augmentation).  Works for 3-D and
    7-D states; the mode is kept.
    """
    p = sd.demo.frames[pivot].b
    rot = yaw_transform(0.0, 0.0, angle)
    move = RigidTransform(rot.A, p - rot.A @ p)
    qz = axis_quat(_Z, angle)

    def moved(d, new_name):
        states = np.array(d.states)
        states[:, :3] = move.to_world(states[:, :3])
        if states.shape[1] == 7:
            states[:, 3:] = quat_multiply(qz, states[:, 3:])
        return Demo(d.times, states, {k: move @ f for k, f in d.frames.items()}, new_name)

    name = name or f'{sd.demo.name}_rot'
    return SyntheticDemo(moved(sd.demo, name), moved(sd.truth, f'{name}_truth'), sd.mode)


def sweeping_with_truth(n_demos, seed=0, region='any', config=SWEEPING, n_augment=0):
    """
    ``n_demos`` sweeping demos 'demo_i'.

    Each followed by ``n_augment`` copies 'demo_i_rot_j' rotated about the dustpan's vertical axis
    by a uniform random angle (rotated copies may leave the table and the region).
    """
    rng = make_rng(seed)
    out = []
    for sd in _generate(sweeping_scene, sweeping_demo, n_demos, rng, region, config):
        out.append(sd)
        out.extend(
            rotate_scene(sd, rng.uniform(-np.pi, np.pi), 'dustpan', f'{sd.demo.name}_rot_{j}')
            for j in range(n_augment))
    return out


# -- splits ----------------------------------------------------------------------------------

class _Task(NamedTuple):
    scene: object
    demo: object
    generate: object
    config: SceneConfig
    n_train: int


_TASK_TABLE = {
    'pouring': _Task(pouring_scene, pouring_demo, pouring_with_truth, POURING, 10),
    'shooting': _Task(shooting_scene, shooting_demo, shooting_with_truth, SHOOTING, 8),
    'sweeping': _Task(sweeping_scene, sweeping_demo, sweeping_with_truth, SWEEPING, 8),
}


def _task(task):
    if task not in _TASK_TABLE:
        raise ValueError(f'task must be one of {TASKS}, got {task!r}')
    return _TASK_TABLE[task]


def task_config(task):
    """Return the default config of ``task``."""
    return _task(task).config


def task_with_truth(task, n_demos, seed=0, region='any', config=None, **options):
    """
    ``n_demos`` :class:`.synthetic.SyntheticDemo` s of ``task`` in ``region``.

    Options go to the task's generator (``modes`` for pouring, ``n_augment`` for sweeping).
    """
    spec = _task(task)
    return spec.generate(n_demos, seed, region, config or spec.config, **options)


class TaskSplit(NamedTuple):
    """
    Training demos, a held-out test demo, its noise-free truth and the true mode labels.

    The labels are None for a single-mode task.
    """

    train: list
    test: Demo
    truth: Demo
    train_modes: tuple
    test_mode: int


def task_split(task, seed=0, n_train=None, train_region='any', test_region='any', config=None,
               **options):
    """
    Return a :class:`TaskSplit` of ``task``.

    ``n_train`` training demos (task default: pouring 10, shooting 8, sweeping 8) in
    ``train_region``, then one test demo named 'test' (truth 'test_truth') in ``test_region``.

    Options go to the generator of the training demos (e.g. ``n_augment`` for
    sweeping: each training demo plus that many rotated copies); the test demo
    is never augmented and its pouring mode is drawn 50/50.  Same seed, same split.
    """
    spec = _task(task)
    config = config or spec.config
    rng = make_rng(seed)
    train = spec.generate(spec.n_train if n_train is None else n_train, rng, train_region, config,
                          **options)
    test = spec.demo(rng, spec.scene(rng, test_region, config), 'test', config)
    modes = None if train[0].mode is None else tuple(sd.mode for sd in train)
    return TaskSplit([sd.demo for sd in train], test.demo, test.truth, modes, test.mode)
