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
Synthetic raw recordings with planted ground truth, for testing and benchmarking the preprocessing.

Built on :mod:`tp_promp_ros.datasets.synthetic`'s pick-and-place motion: a
recording is a rest, the motion, another rest, with sensor noise, optional
glitches and optional tracked object parts (some occluded); a warped family
is one motion performed with different, known timings.

Units: seconds, metres; the truth is exact (noise-free).
"""

from typing import NamedTuple

import numpy as np
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.preprocess.pipeline import RawDemo

from .synthetic import add_sensor_noise
from .synthetic import DEFAULT_CONFIG
from .synthetic import nominal_pick_place_motion
from .synthetic import pick_and_place_path
from .synthetic import pick_and_place_scene
from .synthetic import PICK_FRAME
from .synthetic import PLACE_FRAME
from .synthetic import sample_pick_place_motion
from .synthetic import sample_timing
from .synthetic import time_warp


class RecordingTruth(NamedTuple):
    """
    Planted truth of one raw recording.

    onset: first motion sample (the last at the rest pose); stop: one past the last motion sample;
    clean: (T, 3) noise-free positions (m); progress: (T,) motion progress s in [0, 1] (0 in the
    first rest, 1 in the last); frames: true object poses; glitches: glitched sample indices;
    parts: frame -> (N, 3) part offsets in the object's frame (m, centred on its origin), empty
    without parts.
    """

    onset: int
    stop: int
    clean: np.ndarray
    progress: np.ndarray
    frames: dict
    glitches: np.ndarray
    parts: dict


class Recording(NamedTuple):
    raw: RawDemo
    truth: RecordingTruth


def pick_and_place_motion(rng, frames, config=DEFAULT_CONFIG):
    """
    Return noise-free positions (T, 3) of one pick-and-place motion and its progress.

    At ``config.rate_hz`` from rest to rest, with the progress s (T,):
    :func:`~tp_promp_ros.datasets.synthetic.pick_and_place_demo`'s motion with the same per-demo
    draws (:func:`~tp_promp_ros.datasets.synthetic.sample_pick_place_motion`, duration, time warp),
    its progress exposed.
    """
    motion = sample_pick_place_motion(rng, config)
    _, s = sample_timing(rng, config)
    return pick_and_place_path(frames, s, motion, config), s


def raw_pick_and_place(n_recordings, seed=0, region='train', pause=(0.5, 1.5), n_glitches=0,
                       glitch_size=0.05, n_parts=0, n_occluded=0, part_noise=0.0,
                       config=DEFAULT_CONFIG):
    """
    ``n_recordings`` :class:`Recording` s named 'rec_0', 'rec_1', ...

    Each: a rest of ``pause`` seconds (uniform range) at the start pose, one
    noise-free :func:`pick_and_place_motion` (fresh scene of ``region``), a rest at the end
    pose, all sampled at
    ``config.rate_hz`` with ``config.noise_std`` gaussian noise; then
    ``n_glitches`` samples (not the first or last) displaced by ``glitch_size`` m
    in a random direction.  With ``n_parts`` > 0 each object is observed as
    that many tracked parts (the same object-fixed offsets in every recording,
    within +-4 cm, with ``part_noise`` m gaussian noise) of which
    ``n_occluded`` random ones are NaN in every recording but the first;
    otherwise as its exact pose.
    """
    rng = np.random.default_rng(seed)      # a Generator passes through unchanged
    parts = {}
    if n_parts:
        for frame in (PICK_FRAME, PLACE_FRAME):
            offsets = rng.uniform(-0.04, 0.04, (n_parts, 3))
            parts[frame] = offsets - offsets.mean(axis=0)
    out = []
    for i in range(n_recordings):
        frames = pick_and_place_scene(rng, region, 0, config)
        motion, s = pick_and_place_motion(rng, frames, config)
        n_pre, n_post = (int(round(rng.uniform(*pause) * config.rate_hz)) for _ in range(2))
        clean = np.vstack(
            [np.repeat(motion[:1], n_pre, axis=0), motion,
             np.repeat(motion[-1:], n_post, axis=0)])
        progress = np.concatenate([np.zeros(n_pre), s, np.ones(n_post)])
        noisy = add_sensor_noise(rng, clean, config)
        glitches = np.sort(rng.choice(len(clean) - 2, n_glitches, replace=False) + 1)
        kicks = rng.normal(size=(n_glitches, 3))
        noisy[glitches] += glitch_size * kicks / np.linalg.norm(kicks, axis=1, keepdims=True)
        if n_parts:
            objects = {}
            for frame, offsets in parts.items():
                seen = frames[frame].to_world(offsets) + rng.normal(0.0, part_noise, offsets.shape)
                if i:
                    seen[rng.choice(n_parts, n_occluded, replace=False)] = np.nan
                objects[frame] = seen
        else:
            objects = dict(frames)
        times = np.arange(len(clean)) / config.rate_hz
        truth = RecordingTruth(n_pre, n_pre + len(motion), clean, progress, dict(frames), glitches,
                               parts)
        out.append(Recording(RawDemo(times, noisy, objects, f'rec_{i}'), truth))
    return out


class WarpedDemo(NamedTuple):
    """demo: noise-free positions; progress: (T,) motion progress s in [0, 1] at each sample."""

    demo: Demo
    progress: np.ndarray


def warped_family(n_demos, n_samples, seed=0, warp=0.3, dt=0.08, config=DEFAULT_CONFIG):
    """
    One pick-and-place motion (one scene, one path) performed ``n_demos`` times with known timings.

    Demo k ('warped_k') has ``n_samples`` samples (an int, or one per demo)
    every ``dt`` seconds and progress s = time_warp(u, c1, c2), u = normalized time, with
    c1, c2 uniform in +-``warp`` (< 0.5, monotone).  The true alignment of demo
    b onto demo a: sample i of a matches b's fractional sample
    ``np.interp(a.progress[i], b.progress, np.arange(len(b.progress)))``.
    """
    rng = np.random.default_rng(seed)      # a Generator passes through unchanged
    frames = pick_and_place_scene(rng, 'train', 0, config)
    motion = nominal_pick_place_motion(config)
    counts = np.broadcast_to(n_samples, (n_demos,))
    out = []
    for k, n in enumerate(counts):
        u = np.linspace(0.0, 1.0, int(n))
        s = time_warp(u, *rng.uniform(-warp, warp, 2))
        positions = pick_and_place_path(frames, s, motion, config)
        out.append(
            WarpedDemo(Demo(np.arange(int(n)) * dt, positions, dict(frames), f'warped_{k}'), s))
    return out
