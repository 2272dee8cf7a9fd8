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
Realistic recordings of the synthetic tasks.

Few short demos, coarse and repeated stamps, tracker noise.

They imitate what a motion tracker and a time-aligning export give a new
user, as opposed to the clean 30 Hz demos of :mod:`.synthetic` and
:mod:`.synthetic_tasks`:

- few demos (``n_demos``, 5 - 8 is typical), each 20 - 40 samples at one
  rate of 10 - 15 Hz per set (:class:`RealisticConfig` documents every number);
- little or no rest at the ends: the task's motion from its first to its last
  keyframe, plus 0 - ``max_rest`` s standing still at each end;
- repeated stamps: the stamps are the instants of a reference timeline that
  a DTW alignment matched each sample to.  Where the demo was slower than the
  reference, several consecutive samples match one reference instant and share
  its stamp (runs of 2 - 3 equal stamps at the default ``stamp_warp``); where it
  was faster, reference instants are skipped.  By default (``export='warp'``) the match is a
  random monotone warp drawn for each recording, independent of its motion, that keeps its
  first and last stamp; ``export='aligned'`` is the match a real DTW export makes, each
  recording's gripper speed aligned onto one reference recording's (the training set's
  median-duration one, :func:`aligned_stamps`), so the stamps undo each recording's own
  timing and all of them span the reference's duration;
- tracker noise on the gripper (position, and orientation for 7-D tasks) and
  on each object's pose (one error per object and demo, :attr:`RealisticRecording.frames`;
  the bags add message jitter on top, see :func:`write_recording_bags`).

The noise-free truth of each recording (:attr:`RealisticRecording.truth`) is
a :class:`~tp_promp_ros.core.demos.Demo` at the true, distinct sample times
with the true object poses; :func:`realistic_split` adds held-out test
recordings.  The generator tests code; nothing here is tuned to make a
method look good.

Units: seconds, metres, degrees where a name says so; quaternions (x, y, z, w).
"""

from dataclasses import dataclass
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

from msg_adapters import default_pose_topic
from msg_adapters.bags import demo_bag_messages
from msg_adapters.bags import POSE_STAMPED
from msg_adapters.bags import write_bag
import numpy as np
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.frames import quat_multiply
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.preprocess.dtw import align
from tp_promp_ros.core.preprocess.dtw import median_reference

from .synthetic import add_sensor_noise
from .synthetic import DEFAULT_CONFIG
from .synthetic import make_rng
from .synthetic import pick_and_place_with_truth
from .synthetic import rotvec_to_quat
from .synthetic import time_warp
from .synthetic_tasks import task_config
from .synthetic_tasks import task_with_truth

PICK_PLACE = 'pick_place'
#: The tasks with realistic recordings: pick-and-place (:mod:`.synthetic`) and those of
#: :mod:`.synthetic_tasks`.
REALISTIC_TASKS = (PICK_PLACE, 'shooting', 'sweeping', 'pouring')


#: How the export stamps the recordings: a random warp each, or a DTW alignment onto one.
EXPORTS = ('warp', 'aligned')


@dataclass(frozen=True)
class RealisticConfig:
    """
    Every number of the realistic recordings.

    samples:               motion samples per demo (both ends included): the duration is uniform in
                           (lo - 1) / rate .. (hi - 1) / rate s; rests add a sample or so.
    rate_hz:               the recorder's rate (Hz), one per set, uniform in this range.
    max_rest:              s; each end gets a rest (the first / last pose held) uniform in [0,
    max_rest].
    stamp_warp:            strength a of the export's time warp: the reference timeline runs
    locally at
                           about 1 - a to 1 + a times the demo's own (0
                           <= a < 1; 0 = one stamp per sample).
    export:                'warp' (a random warp per recording, strength ``stamp_warp``) or
                           'aligned' (a DTW alignment onto the reference recording,
                           :func:`aligned_stamps`).
    position_noise:        m, std per axis of the gripper tracker noise.
    orientation_noise_deg: deg, std per axis of the gripper's small random rotation (7-D tasks).
    frame_noise:           (m, deg): std of each object pose's tracking error, one draw per
    object and demo.
    """

    samples: tuple = (20, 40)
    rate_hz: tuple = (10.0, 15.0)
    max_rest: float = 0.1
    stamp_warp: float = 0.6
    export: str = 'warp'
    position_noise: float = 0.002
    orientation_noise_deg: float = 1.0
    frame_noise: tuple = (0.002, 1.0)

    def __post_init__(self):
        if not 0.0 <= self.stamp_warp < 1.0:
            raise ValueError(
                f'stamp_warp must lie in [0, 1) to keep the stamps monotone, got {self.stamp_warp}'
            )
        if self.export not in EXPORTS:
            raise ValueError(f'export must be one of {EXPORTS}, got {self.export!r}')
        if not 2 <= self.samples[0] <= self.samples[1]:
            raise ValueError(
                f'samples must be a range (lo, hi) with 2 <= lo <= hi, got {self.samples}')


REALISTIC = RealisticConfig()


@dataclass(frozen=True)
class RealisticRecording:
    """
    One recording as the export writes it, and its truth.

    times:  (T,) stamps (s) from 0, non-decreasing, with runs of equal stamps.
    states: (T, 3) gripper positions (m) or (T, 7) position + quaternion (x, y, z, w), with
    tracker noise.
    frames: frame name -> the tracked object pose (:class:`RigidTransform`, with its tracking
    error).
    name:   'demo_<i>' or 'test_<i>'.
    truth:  the noise-free recording: a :class:`Demo` at the true sample times (every 1 / rate
    s) with
            the true object poses, named '<name>_truth'.
    mode:   the task's mode label (pouring: 0 left, 1 right), None for single-mode tasks.
    """

    times: np.ndarray
    states: np.ndarray
    frames: dict
    name: str
    truth: Demo
    mode: int = None

    @property
    def dim(self):
        return self.states.shape[1]

    @property
    def repeated(self):
        """Sample whose stamp equals the previous sample's."""
        return int(np.sum(np.diff(self.times) == 0))

    def demo(self):
        """
        Return the recording as a core :class:`Demo`.

        Its repeated stamps are merged, see ``Demo.merged``.
        """
        return Demo(self.times, self.states, dict(self.frames), self.name)


class RealisticSplit(NamedTuple):
    """
    Training and held-out test :class:`RealisticRecording` s of one task.

    With the recorder's rate (Hz).
    """

    train: list
    test: list
    rate_hz: float


def export_stamps(n, rate_hz, c1, c2):
    """
    Stamps (n,) s of n samples matched onto a reference timeline at ``rate_hz``.

    As a DTW export writes them.

    Sample i (true time i / rate) matches the reference instant
    floor((n - 1) w(i / (n - 1))) / rate with w = :func:`.synthetic.time_warp`
    (c1, c2): monotone, same first and last stamp as the truth, equal stamps
    where w is flatter than 1, skipped reference instants where it is steeper.
    """
    u = np.arange(n) / (n - 1)
    return np.floor((n - 1) * time_warp(u, c1, c2) + 1e-9) / rate_hz


def aligned_stamps(recordings, reference, rate_hz):
    """
    Return the recordings with the stamps a DTW export onto ``reference`` gives them.

    Each recording's gripper speed at its true times is aligned onto the reference
    recording's (:func:`~tp_promp_ros.core.preprocess.dtw.align`, the learner's own DTW);
    sample i gets the reference instant it is matched to, floor(r_i) / ``rate_hz``, r_i the
    reference sample the warp maps it to: runs of equal stamps where the recording was slower
    than the reference, skipped instants where it was faster, 0 first and the reference's
    duration last.  ``reference``: a :class:`RealisticRecording`, aligned onto itself (its
    stamps are its true times).
    """
    demos = [Demo(r.truth.times, r.states, dict(r.frames), r.name)
             for r in (reference, *recordings)]
    n_ref = len(reference.truth.times)
    warps = align(demos, 'dtw', reference=0).warps[1:]
    return [replace(r, times=np.floor(np.interp(np.arange(len(r.truth.times)), w.index,
                                                np.arange(n_ref)) + 1e-9) / rate_hz)
            for r, w in zip(recordings, warps)]


def _tracked(rng, pose, position_std, angle_std_deg):
    """
    ``pose`` with a tracking error.

    Gaussian position (m) and a small random rotation (deg per axis).
    """
    dq = rotvec_to_quat(rng.normal(0.0, np.radians(angle_std_deg), 3))
    return RigidTransform.from_pose(pose.b + rng.normal(0.0, position_std, 3),
                                    quat_multiply(pose.quaternion, dq))


def _task_demos(task, n, rng, region, config):
    """``n`` noise-free task demos (their truths are used) at ``config``'s rate and durations."""
    if task == PICK_PLACE:
        return pick_and_place_with_truth(n, rng, region, 0, config)
    return task_with_truth(task, n, rng, region, config)


def _base_config(task):
    if task not in REALISTIC_TASKS:
        raise ValueError(f'task must be one of {REALISTIC_TASKS}, got {task!r}')
    return DEFAULT_CONFIG if task == PICK_PLACE else task_config(task)


def realistic_recordings(task, n_demos, seed=0, region='any', rate_hz=None, prefix='demo',
                         config=REALISTIC):
    """
    Return ``n_demos`` :class:`RealisticRecording` s of ``task``.

    ``task`` is one of :data:`REALISTIC_TASKS`; the recordings are named '<prefix>_<i>', each in a
    fresh scene of ``region``; the rate is drawn unless ``rate_hz`` is given.  With
    ``config.export`` 'aligned' they are stamped by :func:`aligned_stamps` onto the
    median-duration one of them.
    """
    rng = make_rng(seed)
    rate = float(rng.uniform(*config.rate_hz)) if rate_hz is None else float(rate_hz)
    out = _recordings(task, n_demos, rng, region, rate, prefix, config)
    return aligned_stamps(out, _reference(out), rate) if config.export == 'aligned' else out


def _reference(recordings):
    """Return the recording an aligning export stamps the others onto: of median duration."""
    return recordings[median_reference([r.truth for r in recordings])]


def _recordings(task, n_demos, rng, region, rate, prefix, config):
    """
    Return the recordings of :func:`realistic_recordings`, with the random warp's stamps.

    Drawn from ``rng`` at ``rate`` Hz; an 'aligned' export restamps them afterwards (the draws
    are the same either way).

    The motion is the task generator's (keyframes, jitter, time warp, modes),
    sampled at the recorder's rate over (samples - 1) / rate seconds; then the
    rests, the tracker noise and the export's stamps are added.
    """
    base = _base_config(task)
    lo, hi = config.samples
    # durations uniform over (lo - 1) / rate .. (hi - 1) / rate: lo .. hi samples
    task_cfg = replace(base, rate_hz=rate, duration=((lo - 1) / rate, (hi - 1) / rate))
    motions = _task_demos(task, n_demos, rng, region, task_cfg)
    noise = replace(base, noise_std=config.position_noise,
                    orientation_noise_deg=config.orientation_noise_deg)
    out = []
    for i, sd in enumerate(motions):
        name = f'{prefix}_{i}'
        n_pre, n_post = (int(round(rng.uniform(0.0, config.max_rest) * rate)) for _ in range(2))
        clean = sd.truth.states
        clean = np.vstack(
            [np.repeat(clean[:1], n_pre, axis=0), clean,
             np.repeat(clean[-1:], n_post, axis=0)])
        n = len(clean)
        share = rng.uniform()
        c1, c2 = config.stamp_warp * np.array([share, 1.0 - share]) * rng.choice([-1.0, 1.0], 2)
        truth = Demo(np.arange(n) / rate, clean, dict(sd.truth.frames), f'{name}_truth')
        frames = {f: _tracked(rng, pose, *config.frame_noise) for f, pose in truth.frames.items()}
        out.append(
            RealisticRecording(export_stamps(n, rate, c1, c2), add_sensor_noise(rng, clean, noise),
                               frames, name, truth, sd.mode))
    return out


def realistic_split(task, seed=0, n_train=6, n_test=1, train_region='any', test_region='any',
                    config=REALISTIC):
    """
    Return a :class:`RealisticSplit`.

    ``n_train`` recordings 'demo_<i>' in ``train_region``, then ``n_test`` held-out 'test_<i>' in
    ``test_region``, all at one drawn rate.  Same seed, same split.
    """
    rng = make_rng(seed)
    rate = float(rng.uniform(*config.rate_hz))
    train = _recordings(task, n_train, rng, train_region, rate, 'demo', config)
    test = _recordings(task, n_test, rng, test_region, rate, 'test', config)
    if config.export == 'aligned':  # the held-out recordings onto the training set's reference
        reference = _reference(train)
        train, test = (aligned_stamps(r, reference, rate) for r in (train, test))
    return RealisticSplit(train, test, rate)


def write_recording_bags(recordings, folder, gripper_topic='/gripper/pose', object_topics=None,
                         frame_id='world', object_rate_hz=10.0,
                         object_noise=(0.001, np.radians(0.5)), storage='mcap', seed=0):
    """
    One bag per recording, ``folder/<name>``, as the learner reads them; returns the bag paths.

    The gripper on ``gripper_topic`` (PoseStamped) at the recording's own
    stamps, repeated ones included; each object's tracked pose on its topic
    (``object_topics``: frame -> topic, default ``/<frame>/pose``) at
    ``object_rate_hz`` from 0.5 s before the first gripper sample, with
    message jitter ``object_noise`` = (m, rad) seeded by ``seed`` and the
    recording's index (see :func:`msg_adapters.bags.demo_bag_messages`).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, rec in enumerate(recordings):
        topics = object_topics or {f: default_pose_topic(f) for f in rec.frames}
        messages = demo_bag_messages(rec, gripper_topic, topics, frame_id, POSE_STAMPED,
                                     object_rate_hz, object_noise=object_noise, seed=(seed, k))
        write_bag(folder / rec.name, messages, storage)
        paths.append(folder / rec.name)
    return paths
