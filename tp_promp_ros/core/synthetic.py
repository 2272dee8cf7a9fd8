"""Synthetic pick-and-place demonstrations with human-like variability.

World: REP 103 (x forward, y left, z up), metres, seconds.  Objects lie on a
table (x in [0.35, 0.85], y in [-0.45, 0.45], z = 0) with a random yaw.  Frame
'object_a' is the pick object, 'object_b' the place object; optional
'distractor_k' frames are ignored by the motion.

A demo starts at a fixed offset in A's frame (plus ~1 cm jitter), ends at a
fixed offset in B's frame (plus jitter) and in between follows a minimum-jerk
blend of the two object-attached endpoints, lifted by a height bump (peak
0.20-0.30 m) and bent sideways a little.  Each demo lasts 2.5-4 s, runs
through a random smooth monotone time warp and is sampled at 30 Hz with
~1 mm gaussian sensor noise.  So the start is tight in A's frame, the end
tight in B's frame: exactly the structure TP-ProMP exploits.

Extrapolation split (as in the TP-ProMP paper): training scenes have both
objects on the right half of the table (y < 0), test scenes at least one
object well inside the left half (y > 0.10).

Everything is drawn from a ``numpy.random.Generator``; pass a seed or a
generator, and the same seed gives the same demos.

The scene, timing and noise helpers here (:class:`SceneConfig`,
:func:`table_points`, :func:`sample_timing`, :func:`add_sensor_noise`,
:func:`minimum_jerk`, :func:`time_warp`) are shared by the other synthetic
tasks in :mod:`.synthetic_tasks`.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .demos import Demo
from .frames import RigidTransform, quat_multiply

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
    #: Std (degrees, per axis of a small rotation vector) of the orientation sensor noise (7-D demos).
    orientation_noise_deg: float = 0.5


@dataclass(frozen=True)
class PickPlaceConfig(SceneConfig):
    """Every constant of the pick-and-place generator; the defaults are the documented task."""

    #: Gripper start offset in A's frame and end offset in B's frame (m).
    start_offset: tuple = (-0.03, 0.02, 0.10)
    end_offset: tuple = (0.03, -0.02, 0.12)
    #: Std (m, per axis) of the per-demo jitter of those offsets.
    offset_jitter: float = 0.01
    #: Absolute height (m) of the arc at mid-motion, uniform in this range.
    peak_height: tuple = (0.20, 0.30)
    #: Std (m) of the sideways bend of the arc at mid-motion.
    lateral_std: float = 0.015


DEFAULT_CONFIG = PickPlaceConfig()


class SyntheticDemo(NamedTuple):
    """A generated demo, its noise-free ground truth (same times and frames) and its true mode label.

    mode: index of the demo's discrete variant (e.g. pouring from the left = 0
    or the right = 1), None for single-mode tasks.
    """

    demo: Demo
    truth: Demo
    mode: int = None


def _rng(seed):
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def yaw_transform(x, y, yaw, z=0.0, name='frame'):
    """Pose at (x, y, z) rotated by ``yaw`` (rad) about the world z axis."""
    c, s = np.cos(yaw), np.sin(yaw)
    A = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return RigidTransform(A, [x, y, z], name=name)


def frame_yaw(pose):
    """Yaw (rad) of a frame pose about the world z axis."""
    return float(np.arctan2(pose.A[1, 0], pose.A[0, 0]))


def in_training_half(pose, config=DEFAULT_CONFIG):
    """True if the frame's origin lies on the training half of the table (y < split_y)."""
    return bool(pose.b[1] < config.split_y)


def in_region(points_xy, region, config=DEFAULT_CONFIG):
    """True if the scene's objects (n, 2) lie in ``region``.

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


def table_points(rng, n, region='train', config=DEFAULT_CONFIG, min_separation=None, max_tries=10000, accept=None):
    """``n`` random object positions (n, 2) on the table (metres), pairwise >= min_separation apart, in ``region``.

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


def pick_and_place_scene(rng, region='train', n_distractors=0, config=DEFAULT_CONFIG, max_tries=10000):
    """Random frame poses of one scene: 'object_a', 'object_b', then 'distractor_1', ...

    region: 'train' (both objects at y < split_y), 'test' (at least one object
    at y > split_y + test_margin) or 'any' (anywhere on the table).  Distractors are placed
    anywhere on the table.  All objects are at least ``min_separation`` apart
    and have a yaw uniform in [-pi, pi).
    """
    if region not in REGIONS:
        raise ValueError(f'region must be one of {REGIONS}, got {region!r}')
    if n_distractors < 0:
        raise ValueError(f'n_distractors must be >= 0, got {n_distractors}')
    rng = _rng(rng)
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
    return {n: yaw_transform(p[0], p[1], rng.uniform(-np.pi, np.pi), name=n) for n, p in zip(names, points)}


def minimum_jerk(s):
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5: 0 -> 1 with zero velocity and acceleration at both ends."""
    s = np.asarray(s, dtype=float)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)


def height_bump(s):
    """(4 s (1 - s))^2: 0 at both ends (with zero slope), 1 at s = 0.5."""
    s = np.asarray(s, dtype=float)
    return (4.0 * s * (1.0 - s)) ** 2


def time_warp(u, c1, c2):
    """Smooth monotone warp of normalised time u in [0, 1] onto motion progress s in [0, 1].

    s = u + c1 sin(pi u) / pi + c2 sin(2 pi u) / (2 pi); ds/du = 1 + c1 cos(pi u)
    + c2 cos(2 pi u) > 0 whenever |c1| + |c2| < 1, and s(0) = 0, s(1) = 1.
    """
    u = np.asarray(u, dtype=float)
    return u + c1 * np.sin(np.pi * u) / np.pi + c2 * np.sin(2 * np.pi * u) / (2 * np.pi)


def sample_timing(rng, config):
    """Sample times (s) of one demo and its warped motion progress s in [0, 1], both (T,).

    Draws the duration (uniform in ``config.duration``, s) and the two warp
    coefficients (uniform in +-``config.warp``); samples at ``config.rate_hz`` from t = 0.
    """
    if not 0.0 <= config.warp < 0.5:
        raise ValueError(f'warp must lie in [0, 0.5) to keep the time warp monotone, got {config.warp}')
    duration = rng.uniform(*config.duration)
    c1, c2 = rng.uniform(-config.warp, config.warp, 2)
    n = int(round(duration * config.rate_hz)) + 1
    times = np.arange(n) / config.rate_hz
    return times, time_warp(times / times[-1], c1, c2)


def add_sensor_noise(rng, states, config):
    """Noisy copy of states (T, 3) or (T, 7): gaussian position noise (``noise_std`` m per axis) and, for 7-D,
    a random small rotation per sample (rotation vector ~ N(0, ``orientation_noise_deg``^2 I)), q * dq.
    """
    states = np.asarray(states, dtype=float)
    if states.shape[1] == 3:
        return states + rng.normal(0.0, config.noise_std, states.shape)
    out = states.copy()
    out[:, :3] += rng.normal(0.0, config.noise_std, (len(states), 3))
    dq = rotvec_to_quat(rng.normal(0.0, np.radians(config.orientation_noise_deg), (len(states), 3)))
    out[:, 3:] = quat_multiply(states[:, 3:], dq)
    return out


def rotvec_to_quat(v):
    """Unit quaternions (..., 4) as (x, y, z, w) of rotation vectors (..., 3) (axis * angle, radians)."""
    v = np.asarray(v, dtype=float)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(a/2)/a -> 1/2 as a -> 0
    k = np.where(angle > 1e-12, np.sin(0.5 * angle) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([k * v, np.cos(0.5 * angle)], axis=-1)


def pick_and_place_path(frames, s, start_local, end_local, peak_height, lateral):
    """Noise-free gripper positions (N, 3) at motion progress ``s`` (N,) in [0, 1].

    The start ``start_local`` is given in A's frame, the end ``end_local`` in
    B's frame; in between a minimum-jerk blend of the two, plus a height bump
    reaching ``peak_height`` (absolute z, m) at s = 0.5 and a sideways bend of
    ``lateral`` metres (to the left of the start -> end direction).
    """
    s = np.asarray(s, dtype=float)
    start = frames[PICK_FRAME].to_world(start_local)
    end = frames[PLACE_FRAME].to_world(end_local)
    h = minimum_jerk(s)[:, None]
    bump = height_bump(s)[:, None]
    d = end[:2] - start[:2]
    left = np.array([-d[1], d[0], 0.0]) / max(np.linalg.norm(d), 1e-9)
    lift = peak_height - 0.5 * (start[2] + end[2])
    return (1.0 - h) * start + h * end + bump * (lift * np.array([0.0, 0.0, 1.0]) + lateral * left)


def pick_and_place_demo(rng, frames, name='demo', config=DEFAULT_CONFIG):
    """One noisy demo in the scene ``frames`` and its noise-free truth, as a :class:`SyntheticDemo`.

    Per demo it draws the offset jitter, peak height, sideways bend, duration
    and time warp; then samples at ``rate_hz`` from t = 0 and adds sensor noise.
    """
    rng = _rng(rng)
    start_local = np.asarray(config.start_offset) + rng.normal(0.0, config.offset_jitter, 3)
    end_local = np.asarray(config.end_offset) + rng.normal(0.0, config.offset_jitter, 3)
    peak = rng.uniform(*config.peak_height)
    lateral = rng.normal(0.0, config.lateral_std)
    times, s = sample_timing(rng, config)
    clean = pick_and_place_path(frames, s, start_local, end_local, peak, lateral)
    return synthetic_demo(rng, times, clean, frames, name, config)


def synthetic_demo(rng, times, clean, frames, name, config, mode=None):
    """Add sensor noise to the noise-free states ``clean`` (T, 3 or 7) and pack demo, truth ('<name>_truth') and mode."""
    noisy = add_sensor_noise(rng, clean, config)
    frames = dict(frames)
    return SyntheticDemo(Demo(times, noisy, frames, name=name), Demo(times, clean, frames, name=f'{name}_truth'), mode)


def pick_and_place_with_truth(n_demos, seed=0, region='train', n_distractors=0, config=DEFAULT_CONFIG):
    """``n_demos`` :class:`SyntheticDemo` s, each in a fresh random scene of ``region``, named 'demo_i'."""
    rng = _rng(seed)
    out = []
    for i in range(n_demos):
        frames = pick_and_place_scene(rng, region, n_distractors, config)
        out.append(pick_and_place_demo(rng, frames, f'demo_{i}', config))
    return out


def pick_and_place(n_demos, seed=0, region='train', n_distractors=0, config=DEFAULT_CONFIG):
    """``n_demos`` noisy demos (list of :class:`Demo`), each in a fresh random scene of ``region``."""
    return [sd.demo for sd in pick_and_place_with_truth(n_demos, seed, region, n_distractors, config)]


def extrapolation_split_with_truth(seed=0, n_train=6, n_distractors=0, config=DEFAULT_CONFIG):
    """Training demos (both objects at y < split_y), a test demo (an object at y > split_y + margin), its truth.

    Returns (train: list[Demo], test: Demo, test_truth: Demo); the test demo is
    named 'test' and its truth 'test_truth'.
    """
    rng = _rng(seed)
    train = pick_and_place(n_train, rng, 'train', n_distractors, config)
    frames = pick_and_place_scene(rng, 'test', n_distractors, config)
    test, truth, _ = pick_and_place_demo(rng, frames, 'test', config)
    return train, test, truth


def extrapolation_split(seed=0, n_train=6, n_distractors=0, config=DEFAULT_CONFIG):
    """(train demos, test demo) of :func:`extrapolation_split_with_truth`, same seed, same demos."""
    train, test, _ = extrapolation_split_with_truth(seed, n_train, n_distractors, config)
    return train, test
