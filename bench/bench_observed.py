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
The predictor's per-update cost with an observed gripper at 30 Hz, against the scene alone.

    .venv/bin/python bench/bench_observed.py [--tasks pick_place pouring] [--seed 0]

Per task a model is fit on 6 realistic recordings (pouring: 2 modes) and its observation
trust calibrated (``calibrate_observation``); the held-out recording's gripper, resampled to
30 Hz along its true times, is fed as serialized PoseStamped to what the node runs per
message, in this process: ``read_pose``, :class:`~tp_promp_ros.nodes.observed.Follower`, and
when it re-estimates (``observed_rate``, the node's default 10 Hz, and at most half the node
time) :func:`~tp_promp_ros.nodes.prediction.streamed_step` and the serialized messages.  The
node clock is the stream's stamps.  Scene-only: the same prediction and messages with no
motion followed (what every object-pose update costs).  Prints p50 / p99 / max (ms) per pose
message, per re-estimating one, and of the scene-only prediction, and their ratios; the
re-estimations over PREDICTION_BUDGET_S.  One BLAS thread, and the node's freed memory kept
(:mod:`tp_promp_ros.freed_memory`, set on importing ``tp_promp_ros.nodes``).
"""

import argparse
import time

# before numpy loads: OpenBLAS reads its thread count once, when numpy imports it
from tp_promp_ros import single_blas_thread  # noqa: F401,I100
from msg_adapters.bags import POSE_STAMPED, pose_stamped, TYPESTORE  # noqa: I100
import numpy as np
from tp_promp_ros.core.observe import calibrate_observation
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.realistic import realistic_split
from tp_promp_ros.nodes.observed import Follower
from tp_promp_ros.nodes.parameters import PREDICTION_BUDGET_S, PREDICTOR
from tp_promp_ros.nodes.prediction import messages, streamed_step
from tp_promp_ros.nodes.scene import ObjectPose, read_pose, Scene, Settings

RATE_HZ = 30.0
COMPONENTS = {'pouring': 2}


def stream(recording):
    """Return the gripper at 30 Hz along its true times: stamps (ns) and serialized poses."""
    truth = recording.truth
    times = np.arange(0.0, truth.times[-1] + 1e-9, 1.0 / RATE_HZ)
    states = np.column_stack([np.interp(times, truth.times, recording.states[:, k])
                              for k in range(recording.states.shape[1])])
    stamps = [1_700_000_000_000_000_000 + round(t * 1e9) for t in times]
    q = (0.0, 0.0, 0.0, 1.0)
    return stamps, [bytes(TYPESTORE.serialize_cdr(pose_stamped(
        t, 'world', s[:3], s[3:7] / np.linalg.norm(s[3:7]) if len(s) == 7 else q), POSE_STAMPED))
        for t, s in zip(stamps, states)]


def percentiles(seconds):
    """Return 'p50 / p99 / max ms' of a list of seconds."""
    ms = 1e3 * np.asarray(seconds)
    return f'{np.percentile(ms, 50):.2f} / {np.percentile(ms, 99):.2f} / {ms.max():.2f}'


def run(task, seed):
    """Time one task; print its lines."""
    split = realistic_split(task, seed=seed, n_test=1)
    demos = [r.demo() for r in split.train]
    began = time.perf_counter()
    model = calibrate_observation(TPProMP.fit(demos, n_components=COMPONENTS.get(task, 1)),
                                  demos)
    calibrate_s = time.perf_counter() - began
    settings = Settings.of({n: s.default for n, s in PREDICTOR.items()})
    plan, test = model.at_phases(settings.phases), split.test[0]
    scene, follower = Scene(), Follower()
    poses, start_ns = test.frames, 1_700_000_000_000_000_000
    scene.poses = {f: ObjectPose.of(p, p.quaternion, start_ns, start_ns) for f, p in poses.items()}
    per_message, re_estimating, scene_only, over = [], [], [], 0
    for stamp, raw in zip(*stream(test)):
        began = time.perf_counter()
        follower.add(read_pose(raw, 'gripper', 'world', model.duration, stamp), settings)
        due = follower.due(stamp, settings)
        if due:
            step, stamp_ns, _ = streamed_step(plan, scene, follower, poses, start_ns, stamp,
                                              settings, 'world')
            messages(step[0], False, stamp_ns, [], settings, 'world')
            over += follower.spent() is not None
        per_message.append(time.perf_counter() - began)
        if due:
            re_estimating.append(per_message[-1])
    idle = Follower()
    for _ in range(len(per_message)):
        began = time.perf_counter()
        step, stamp_ns, _ = streamed_step(plan, scene, idle, poses, start_ns, start_ns, settings,
                                          'world')
        messages(step[0], False, stamp_ns, [], settings, 'world')
        scene_only.append(time.perf_counter() - began)
    weights = '+'.join(str(c.n_weights) for c in model.components)
    print(f'{task}: {model.dim}-D, {weights} weights, calibrate_observation {calibrate_s:.1f} s; '
          f'{len(per_message)} poses at 30 Hz, {len(re_estimating)} re-estimations')
    print(f'  per pose message    {percentiles(per_message)} ms (p50 / p99 / max)')
    print(f'  per re-estimation   {percentiles(re_estimating)} ms; {over} over the '
          f'{1e3 * PREDICTION_BUDGET_S:.0f} ms budget')
    print(f'  scene-only          {percentiles(scene_only)} ms')
    ratio = np.median(re_estimating) / np.median(scene_only)
    print(f'  ratios (p50): per pose {np.median(per_message) / np.median(scene_only):.2f}x, '
          f'per re-estimation {ratio:.1f}x the scene-only prediction')


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--tasks', nargs='+', default=['pick_place', 'pouring'])
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args()
    for task in args.tasks:
        run(task, args.seed)


if __name__ == '__main__':
    main()
