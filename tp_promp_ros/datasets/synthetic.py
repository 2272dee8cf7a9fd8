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
Synthetic pick-and-place demonstrations with human-like variability.

World: REP 103 (x forward, y left, z up), metres, seconds.  Objects lie on a
table (x in [0.35, 0.85], y in [-0.45, 0.45], z = 0) with a random yaw.  Frame
'object_a' is the pick object, 'object_b' the place object; optional
'distractor_k' frames are ignored by the motion.

The motion is shaped by the objects, as a real pick and place is: A sits in a
holder open towards A's -x, B is a holder entered along B's -x from its +x
side.  A demo starts at the grasp (an offset of 7 cm on A's -x side, 5 cm up,
in A's frame), pulls A out along A's -x axis while lifting (to a retreat
point 12 cm further along A's -x and 8 cm higher), carries it over a
moderate arc (4-8 cm above the straight line) to an approach point 12 cm out
along B's +x axis and 8 cm up, and comes in along B's axis to the place pose
(7 cm on B's +x side, 6 cm up, in B's frame).  The four keypoints are joined
by minimum-jerk submovements that overlap a little in time, so the gripper
slows at the retreat and approach points without stopping
(:func:`keyframe_path` with ``overlap``).  The first third of the motion is
thus fixed in A's frame, the last third in B's frame and only the transport
between depends on both: the structure TP-ProMP exploits, and one that a
frame-less method placing the start and end by world-axis offsets (object
yaw ignored) cannot reproduce.  Per demo the keypoints are jittered (~1 cm
per axis), the arc height, the knot times, the duration (2.5-4 s) and a
smooth monotone time warp are drawn; samples at 30 Hz with ~1 mm gaussian
sensor noise.  :class:`PickPlaceConfig` documents every number.

Extrapolation split (as in the TP-ProMP paper): training scenes have both
objects on the right half of the table (y < 0), test scenes at least one
object well inside the left half (y > 0.10).

Everything is drawn from a ``numpy.random.Generator``; pass a seed or a
generator, and the same seed gives the same demos.

The scene, timing, path and noise helpers here (:class:`SceneConfig`,
:func:`table_points`, :func:`sample_timing`, :func:`add_sensor_noise`,
:func:`minimum_jerk`, :func:`time_warp`, :func:`keyframe_path`,
:func:`jitter_knots`) are shared by the other synthetic tasks in
:mod:`.synthetic_tasks`.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.frames import quat_multiply
from tp_promp_ros.core.frames import RigidTransform

PICK_FRAME = 'object_a'
PLACE_FRAME = 'object_b'
REGIONS = ('train', 'test', 'any')


@dataclass(frozen=True)
class SceneConfig:
    """Constants every synthetic task shares: table, train/test regions, timing, sensor noise."""

    #: Table area objects are placed on (world x and y, metres); objects sit at z = 0.
    table_x: tuple = (0.35, 0.85)
    table_y: tuple = (-0.45, 0.45)
    #: Training objects have y < split_y; a test scene has >= 1 object with
    #: y > split_y + test_margin (clearly outside the training half).
    split_y: float = 0.0
    test_margin: float = 0.10
    #: Smallest distance (m) between any two objects of a scene.
    min_separation: float = 0.20
    #: Demo duration (s), uniform in this range, and sampling rate (Hz).
    duration: tuple = (2.5, 4.0)
    rate_hz: float = 30.0
    #: Time-warp strength: coefficients c1, c2 of the warp are uniform in +-this (< 0.5).
    warp: float = 0.12
    #: Std (m, per axis) of the gaussian sensor noise on every position sample.
    noise_std: float = 0.001
    #: Std (degrees, per axis of a small rotation vector) of the orientation sensor noise (7-D
    #: demos).
    orientation_noise_deg: float = 0.5


@dataclass(frozen=True)
class PickPlaceConfig(SceneConfig):
    """
    Every constant of the pick-and-place generator; the defaults are the documented task (metres).

    Keypoints of the path, in the frame of the object they belong to:
    grasp = ``start_offset`` (A), retreat = grasp + ``retreat`` (A), approach
    = place + ``approach`` (B), place = ``end_offset`` (B).
    """

    #: Grasp (the gripper's start) in A's frame: a handle 7 cm behind A's centre (-x), 5 cm up.
    start_offset: tuple = (-0.07, 0.0, 0.05)
    #: Lift-off, from the grasp, in A's frame: A is pulled out of its holder along its -x and
    #: raised.
    retreat: tuple = (-0.12, 0.0, 0.08)
    #: Approach, from the place pose, in B's frame: B's holder is entered along -x from 12 cm out
    #: on +x, from above.
    approach: tuple = (0.12, 0.0, 0.08)
    #: Place pose (the gripper's end) in B's frame: 7 cm in front of B's centre (+x), 6 cm up.
    end_offset: tuple = (0.07, 0.0, 0.06)
    #: Std (m, per axis) of the per-demo jitter of each keypoint (grasp, retreat, approach, place).
    offset_jitter: float = 0.01
    #: Height (m) of the transport arc above the straight retreat -> approach line at its middle,
    #: uniform.
    lift: tuple = (0.04, 0.08)
    #: Motion progress at the grasp, retreat, approach and place keypoints; interior knots
    #: jittered by
    #: uniform +-knot_jitter per demo (how long a person takes to lift off and to line up varies).
    knots: tuple = (0.0, 0.3, 0.7, 1.0)
    knot_jitter: float = 0.03
    #: Progress by which consecutive minimum-jerk submovements overlap: the transport starts
    #: before the
    #: lift-off ends (and the approach before the transport ends), so the gripper slows but never
    #: stops.
    overlap: float = 0.05


DEFAULT_CONFIG = PickPlaceConfig()


class SyntheticDemo(NamedTuple):
    """
    A generated demo, its noise-free ground truth (same times and frames) and its true mode label.

    mode: index of the demo's discrete variant (e.g. pouring from the left = 0
    or the right = 1), None for single-mode tasks.
    """

    demo: Demo
    truth: Demo
    mode: int = None


def make_rng(seed):
    """Return ``seed`` if it is a numpy Generator, else a new ``default_rng(seed)``."""
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def yaw_transform(x, y, yaw, z=0.0, name='frame'):
    """Pose at (x, y, z) rotated by ``yaw`` (rad) about the world z axis."""
    c, s = np.cos(yaw), np.sin(yaw)
    A = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return RigidTransform(A, [x, y, z], name=name)


def frame_yaw(pose):
    """Yaw (rad) of a frame pose about the world z axis."""
    return float(np.arctan2(pose.A[1, 0], pose.A[0, 0]))


def in_region(points_xy, region, config=DEFAULT_CONFIG):
    """
    Return True if the scene's objects (n, 2) lie in ``region``.

    'train': every object at y < split_y; 'test': at least one object at
    y > split_y + test_margin; 'any': always.
    """
    if region not in REGIONS:
        raise ValueError(f'region must be one of {REGIONS}, got {region!r}')
    ys = np.asarray(points_xy, dtype=float).reshape(-1, 2)[:, 1]
    if region == 'train':
        return bool(np.all(ys < config.split_y))
    if region == 'test':
        return bool(ys.max() > config.split_y + config.test_margin)
    return True


def table_points(rng, n, region='train', config=DEFAULT_CONFIG, min_separation=None,
                 max_tries=10000, accept=None):
    """
    ``n`` random object positions (n, 2) on the table (metres), pairwise >= min_separation apart.

    In ``region``.

    For region 'train' the y range is cut to [table_y[0], split_y).  Draws x, y
    per point in order and retries the whole scene until it fits; ``accept``
    (points -> bool) adds a task's own condition.
    """
    if region not in REGIONS:
        raise ValueError(f'region must be one of {REGIONS}, got {region!r}')
    sep = config.min_separation if min_separation is None else min_separation
    (x0, x1), (y0, y1) = config.table_x, config.table_y
    ys = (y0, config.split_y) if region == 'train' else (y0, y1)
    for _ in range(max_tries):
        pts = np.array([[rng.uniform(x0, x1), rng.uniform(*ys)] for _ in range(n)])
        far = all(np.linalg.norm(pts[i] - pts[j]) >= sep for i in range(n) for j in range(i))
        if far and in_region(pts, region, config) and (accept is None or accept(pts)):
            return pts
    raise RuntimeError(f'no {region!r} scene with separation {sep} m in {max_tries} tries')


def pick_and_place_scene(rng, region='train', n_distractors=0, config=DEFAULT_CONFIG,
                         max_tries=10000):
    """
    Random frame poses of one scene: 'object_a', 'object_b', then 'distractor_1', ...

    region: 'train' (both objects at y < split_y), 'test' (at least one object
    at y > split_y + test_margin) or 'any' (anywhere on the table).  Distractors are placed
    anywhere on the table.  All objects are at least ``min_separation`` apart
    and have a yaw uniform in [-pi, pi).
    """
    if region not in REGIONS:
        raise ValueError(f'region must be one of {REGIONS}, got {region!r}')
    if n_distractors < 0:
        raise ValueError(f'n_distractors must be >= 0, got {n_distractors}')
    rng = make_rng(rng)
    (x0, x1), (y0, y1) = config.table_x, config.table_y
    points = list(table_points(rng, 2, region, config, max_tries=max_tries))
    for _ in range(n_distractors):
        for _ in range(max_tries):
            d = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
            if min(np.linalg.norm(d - p) for p in points) >= config.min_separation / 2:
                break
        else:
            raise RuntimeError(f'no room for {n_distractors} distractors on the table')
        points.append(d)
    names = [PICK_FRAME, PLACE_FRAME] + [f'distractor_{k + 1}' for k in range(n_distractors)]
    return {
        n: yaw_transform(p[0], p[1], rng.uniform(-np.pi, np.pi), name=n)
        for n, p in zip(names, points)
    }


def minimum_jerk(s):
    """
    Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5.

    0 -> 1 with zero velocity and acceleration at both ends.
    """
    s = np.asarray(s, dtype=float)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def height_bump(s):
    """(4 s (1 - s))^2: 0 at both ends (with zero slope), 1 at s = 0.5."""
    s = np.asarray(s, dtype=float)
    return (4.0 * s * (1.0 - s)) ** 2


def jitter_knots(rng, knots, jitter):
    """
    Knot progress values (K,) with every interior knot moved by uniform +-``jitter``.

    Ends stay at 0 and 1.
    """
    knots = np.array(knots, dtype=float)
    gaps = np.diff(knots)
    if knots[0] != 0.0 or knots[-1] != 1.0 or np.any(gaps <= 2 * jitter):
        raise ValueError(
            f'knots must run from 0 to 1 with gaps > 2 * jitter ({2 * jitter}), got '
            f'{knots.tolist()}'
        )
    knots[1:-1] += rng.uniform(-jitter, jitter, len(knots) - 2)
    return knots


def keyframe_path(s, knots, values, lift=None, overlap=0.0):
    """
    Minimum-jerk submovements between ``values`` (K, ...) held at progress ``knots`` (K,).

    S (N,) in [0, 1].

    Submovement k moves from values[k] to values[k + 1] on a minimum-jerk
    profile; the path is their sum (Flash & Henis' superposition of
    submovements).  With ``overlap`` = 0 submovement k runs from knots[k] to
    knots[k + 1], so every segment starts and ends at rest on its keyframes.
    With ``overlap`` > 0 (progress units) each submovement starts that much
    before its knot and ends that much after (never before 0 or after 1): the
    path rounds the interior keyframes, passing near them without stopping,
    and still starts at values[0] and ends at values[-1] at rest.  ``lift``
    (K - 1,) metres raises submovement k by ``lift[k] * height_bump`` along the
    last axis of the values (z for positions): an arc over obstacles.
    """
    if not overlap >= 0.0:
        raise ValueError(f'overlap must be >= 0, got {overlap}')
    s = np.asarray(s, dtype=float)
    knots = np.asarray(knots, dtype=float)
    values = np.asarray(values, dtype=float)
    n = len(knots) - 1
    k = np.clip(np.searchsorted(knots, s, side='right') - 1, 0, n - 1)
    begin = np.maximum(knots[:-1] - overlap * (np.arange(n) > 0), 0.0)
    end = np.minimum(knots[1:] + overlap * (np.arange(n) < n - 1), 1.0)
    u = np.clip((s[..., None] - begin) / (end - begin), 0.0, 1.0)              # (N, K - 1)
    # the sum of the submovements from values[0], written as values[k] plus each submovement's
    # progress
    # (minus 1 for those before k): without overlap those are exactly 0, so the sum is values[k] +
    # h_k step_k
    h = minimum_jerk(u) - (np.arange(n) < k[..., None])
    step = np.diff(values, axis=0)
    h = h.reshape(h.shape + (1,) * (values.ndim - 1))
    out = values[k] + (h * step).sum(axis=s.ndim)
    if lift is not None:
        out[..., -1] += (np.asarray(lift, dtype=float) * height_bump(u)).sum(axis=-1)
    return out


def time_warp(u, c1, c2):
    """
    Smooth monotone warp of normalised time u in [0, 1] onto motion progress s in [0, 1].

    s = u + c1 sin(pi u) / pi + c2 sin(2 pi u) / (2 pi); ds/du = 1 + c1 cos(pi u)
    + c2 cos(2 pi u) > 0 whenever |c1| + |c2| < 1, and s(0) = 0, s(1) = 1.
    """
    u = np.asarray(u, dtype=float)
    return u + c1 * np.sin(np.pi * u) / np.pi + c2 * np.sin(2 * np.pi * u) / (2 * np.pi)


def sample_timing(rng, config):
    """
    Sample times (s) of one demo and its warped motion progress s in [0, 1], both (T,).

    Draws the duration (uniform in ``config.duration``, s) and the two warp
    coefficients (uniform in +-``config.warp``); samples at ``config.rate_hz`` from t = 0.
    """
    if not 0.0 <= config.warp < 0.5:
        raise ValueError(
            f'warp must lie in [0, 0.5) to keep the time warp monotone, got {config.warp}')
    duration = rng.uniform(*config.duration)
    c1, c2 = rng.uniform(-config.warp, config.warp, 2)
    n = int(round(duration * config.rate_hz)) + 1
    times = np.arange(n) / config.rate_hz
    return times, time_warp(times / times[-1], c1, c2)


def add_sensor_noise(rng, states, config):
    """
    Noisy copy of states (T, 3) or (T, 7).

    Gaussian position noise (``noise_std`` m per axis) and, for 7-D, a random small rotation per
    sample (rotation vector ~ N(0, ``orientation_noise_deg``^2 I)), q * dq.
    """
    states = np.asarray(states, dtype=float)
    if states.shape[1] == 3:
        return states + rng.normal(0.0, config.noise_std, states.shape)
    out = states.copy()
    out[:, :3] += rng.normal(0.0, config.noise_std, (len(states), 3))
    dq = rotvec_to_quat(rng.normal(0.0, np.radians(config.orientation_noise_deg),
                                   (len(states), 3)))
    out[:, 3:] = quat_multiply(states[:, 3:], dq)
    return out


def rotvec_to_quat(v):
    """
    Return unit quaternions (..., 4) as (x, y, z, w) of rotation vectors (..., 3).

    A rotation vector is axis * angle, radians.
    """
    v = np.asarray(v, dtype=float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(a/2)/a -> 1/2 as a -> 0
    k = np.where(angle > 1e-12, np.sin(0.5 * angle) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([k * v, np.cos(0.5 * angle)], axis=-1)


class PickPlaceMotion(NamedTuple):
    """
    One pick-and-place demo's own draws (see :class:`PickPlaceConfig`).

    grasp and retreat (3,): keypoints in object_a's frame; approach and place
    (3,): keypoints in object_b's frame (m); lift: arc height (m) of the
    transport; knots (4,): motion progress at the four keypoints.
    """

    grasp: np.ndarray
    retreat: np.ndarray
    approach: np.ndarray
    place: np.ndarray
    lift: float
    knots: np.ndarray


def sample_pick_place_motion(rng, config=DEFAULT_CONFIG):
    """
    Draw one demo's :class:`PickPlaceMotion`.

    Each keypoint jittered by N(0, offset_jitter^2) per axis, the lift uniform in ``config.lift``,
    the interior knots by :func:`jitter_knots`.
    """
    rng = make_rng(rng)
    grasp = np.asarray(config.start_offset) + rng.normal(0.0, config.offset_jitter, 3)
    place = np.asarray(config.end_offset) + rng.normal(0.0, config.offset_jitter, 3)
    retreat = grasp + np.asarray(config.retreat) + rng.normal(0.0, config.offset_jitter, 3)
    approach = place + np.asarray(config.approach) + rng.normal(0.0, config.offset_jitter, 3)
    lift = rng.uniform(*config.lift)
    return PickPlaceMotion(grasp, retreat, approach, place, lift,
                           jitter_knots(rng, config.knots, config.knot_jitter))


def nominal_pick_place_motion(config=DEFAULT_CONFIG):
    """
    Return the :class:`PickPlaceMotion` without any per-demo variability.

    Mean lift, nominal knots.
    """
    grasp, place = np.asarray(config.start_offset,
                              dtype=float), np.asarray(config.end_offset, dtype=float)
    return PickPlaceMotion(grasp, grasp + config.retreat, place + config.approach, place,
                           float(np.mean(config.lift)), np.array(config.knots, dtype=float))


def pick_and_place_path(frames, s, motion, config=DEFAULT_CONFIG):
    """
    Return noise-free gripper positions (N, 3) at motion progress ``s`` (N,).

    ``s`` in [0, 1] of ``motion`` (a :class:`PickPlaceMotion`) in the scene ``frames``.

    Grasp -> retreat (lift-off along A's axis), retreat -> approach (transport,
    raised by ``motion.lift`` at its middle), approach -> place (along B's
    axis): :func:`keyframe_path` through the keypoints mapped to the world,
    submovements overlapping by ``config.overlap``.
    """
    a, b = frames[PICK_FRAME], frames[PLACE_FRAME]
    points = [a.to_world(motion.grasp), a.to_world(motion.retreat), b.to_world(motion.approach),
              b.to_world(motion.place)]
    return keyframe_path(s, motion.knots, points, lift=[0.0, motion.lift, 0.0],
                         overlap=config.overlap)


def pick_and_place_demo(rng, frames, name='demo', config=DEFAULT_CONFIG):
    """
    One noisy demo in the scene ``frames`` and its noise-free truth, as a :class:`SyntheticDemo`.

    Per demo it draws the :class:`PickPlaceMotion` (keypoint jitter, lift, knot
    times), then the duration and time warp; samples at ``rate_hz`` from t = 0
    and adds sensor noise.
    """
    rng = make_rng(rng)
    motion = sample_pick_place_motion(rng, config)
    times, s = sample_timing(rng, config)
    return synthetic_demo(rng, times, pick_and_place_path(frames, s, motion, config), frames, name,
                          config)


def synthetic_demo(rng, times, clean, frames, name, config, mode=None):
    """
    Add sensor noise to the noise-free states ``clean`` (T, 3 or 7) and pack the demo.

    The result holds the demo, its truth ('<name>_truth') and the mode.
    """
    noisy = add_sensor_noise(rng, clean, config)
    frames = dict(frames)
    return SyntheticDemo(Demo(times, noisy, frames, name=name),
                         Demo(times, clean, frames, name=f'{name}_truth'), mode)


def pick_and_place_with_truth(n_demos, seed=0, region='train', n_distractors=0,
                              config=DEFAULT_CONFIG):
    """
    ``n_demos`` :class:`SyntheticDemo` s.

    Each in a fresh random scene of ``region``, named 'demo_i'.
    """
    rng = make_rng(seed)
    out = []
    for i in range(n_demos):
        frames = pick_and_place_scene(rng, region, n_distractors, config)
        out.append(pick_and_place_demo(rng, frames, f'demo_{i}', config))
    return out


def pick_and_place(n_demos, seed=0, region='train', n_distractors=0, config=DEFAULT_CONFIG):
    """
    ``n_demos`` noisy demos (list of :class:`Demo`).

    Each in a fresh random scene of ``region``.
    """
    return [
        sd.demo for sd in pick_and_place_with_truth(n_demos, seed, region, n_distractors, config)
    ]


def extrapolation_split_with_truth(seed=0, n_train=6, n_distractors=0, config=DEFAULT_CONFIG):
    """
    Return training demos, a test demo outside their region and its truth.

    Both objects of a training demo lie at y < split_y, an object of the test demo at y > split_y +
    margin.

    Returns (train: list[Demo], test: Demo, test_truth: Demo); the test demo is
    named 'test' and its truth 'test_truth'.
    """
    rng = make_rng(seed)
    train = pick_and_place(n_train, rng, 'train', n_distractors, config)
    frames = pick_and_place_scene(rng, 'test', n_distractors, config)
    test, truth, _ = pick_and_place_demo(rng, frames, 'test', config)
    return train, test, truth
