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
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .demos import Demo
from .frames import RigidTransform

PICK_FRAME = 'object_a'
PLACE_FRAME = 'object_b'
REGIONS = ('train', 'test', 'any')


@dataclass(frozen=True)
class PickPlaceConfig:
    """Every constant of the generator; the defaults are the documented task."""

    #: Table area objects are placed on (world x and y, metres); objects sit at z = 0.
    table_x: tuple = (0.35, 0.85)
    table_y: tuple = (-0.45, 0.45)
    #: Training objects have y < split_y; a test scene has >= 1 object with
    #: y > split_y + test_margin (clearly outside the training half).
    split_y: float = 0.0
    test_margin: float = 0.10
    #: Smallest distance (m) between any two objects of a scene.
    min_separation: float = 0.20
    #: Gripper start offset in A's frame and end offset in B's frame (m).
    start_offset: tuple = (-0.03, 0.02, 0.10)
    end_offset: tuple = (0.03, -0.02, 0.12)
    #: Std (m, per axis) of the per-demo jitter of those offsets.
    offset_jitter: float = 0.01
    #: Absolute height (m) of the arc at mid-motion, uniform in this range.
    peak_height: tuple = (0.20, 0.30)
    #: Std (m) of the sideways bend of the arc at mid-motion.
    lateral_std: float = 0.015
    #: Demo duration (s), uniform in this range, and sampling rate (Hz).
    duration: tuple = (2.5, 4.0)
    rate_hz: float = 30.0
    #: Time-warp strength: coefficients c1, c2 of the warp are uniform in +-this (< 0.5).
    warp: float = 0.12
    #: Std (m, per axis) of the gaussian sensor noise on every sample.
    noise_std: float = 0.001


DEFAULT_CONFIG = PickPlaceConfig()


class SyntheticDemo(NamedTuple):
    """A generated demo and its noise-free ground truth (same times and frames)."""

    demo: Demo
    truth: Demo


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


def _region_ok(a_xy, b_xy, region, config):
    if region == 'train':
        return a_xy[1] < config.split_y and b_xy[1] < config.split_y
    if region == 'test':
        return max(a_xy[1], b_xy[1]) > config.split_y + config.test_margin
    return True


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
    if region == 'train':
        ya = (y0, config.split_y)
    else:
        ya = (y0, y1)
    for _ in range(max_tries):
        a = np.array([rng.uniform(x0, x1), rng.uniform(*ya)])
        b = np.array([rng.uniform(x0, x1), rng.uniform(*ya)])
        if np.linalg.norm(a - b) >= config.min_separation and _region_ok(a, b, region, config):
            break
    else:
        raise RuntimeError(f'no {region!r} scene with separation {config.min_separation} m in {max_tries} tries')
    points = [a, b]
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
    if not 0.0 <= config.warp < 0.5:
        raise ValueError(f'warp must lie in [0, 0.5) to keep the time warp monotone, got {config.warp}')
    rng = _rng(rng)
    start_local = np.asarray(config.start_offset) + rng.normal(0.0, config.offset_jitter, 3)
    end_local = np.asarray(config.end_offset) + rng.normal(0.0, config.offset_jitter, 3)
    peak = rng.uniform(*config.peak_height)
    lateral = rng.normal(0.0, config.lateral_std)
    duration = rng.uniform(*config.duration)
    c1, c2 = rng.uniform(-config.warp, config.warp, 2)
    n = int(round(duration * config.rate_hz)) + 1
    times = np.arange(n) / config.rate_hz
    s = time_warp(times / times[-1], c1, c2)
    clean = pick_and_place_path(frames, s, start_local, end_local, peak, lateral)
    noisy = clean + rng.normal(0.0, config.noise_std, clean.shape)
    frames = dict(frames)
    return SyntheticDemo(Demo(times, noisy, frames, name=name), Demo(times, clean, frames, name=f'{name}_truth'))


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
    test, truth = pick_and_place_demo(rng, frames, 'test', config)
    return train, test, truth


def extrapolation_split(seed=0, n_train=6, n_distractors=0, config=DEFAULT_CONFIG):
    """(train demos, test demo) of :func:`extrapolation_split_with_truth`, same seed, same demos."""
    train, test, _ = extrapolation_split_with_truth(seed, n_train, n_distractors, config)
    return train, test
