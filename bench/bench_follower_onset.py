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
The follower's time base on the realistic recordings: the model's onset against none.

    .venv/bin/python bench/bench_follower_onset.py [--tasks pick_place ...] [--seed 0]
        [--splits 30] [--fractions 0.1 0.2 0.3 0.5]

Per task and split (``realistic_split(task, seed + i)``), a model fit on the 6 training
recordings (pouring: two components) with its observation trust calibrated; the held-out
recording is fed, at its true times from its first sample (a live stream), to what the
predictor runs per gripper pose (:class:`~tp_promp_ros.nodes.observed.Follower`, the default
parameters), up to each observed fraction of its samples, and re-estimated once in its scene.
The follower times its samples from the model's onset (:func:`~tp_promp_ros.nodes.observed.onset`,
the default) or from its start sample (onset 0, the alternative).  Scored as ``bench_online.py``
scores the core (:func:`~tp_promp_ros.core.observe.errors_after` at ``ERROR_PHASES``): the rest
of the motion after the true phase of the last sample and the end (mm), |phase error| and how
often the most probable mode is the nearest one (``nearest_mode``).  Splits where the follower
has not started by then (the gripper not yet 1 cm from its rest) are counted, not scored.
"""

import argparse

from tp_promp_ros import single_blas_thread  # noqa: F401,I100
import numpy as np  # noqa: I100
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.observe import (calibrate_observation, ERROR_PHASES, errors_after,
                                       nearest_mode)
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.realistic import realistic_split, REALISTIC_TASKS
import tp_promp_ros.nodes.observed as observed
from tp_promp_ros.nodes.parameters import PREDICTOR
from tp_promp_ros.nodes.scene import ObjectPose, Settings

COMPONENTS = {'pouring': 2}
SETTINGS = Settings.of({n: s.default for n, s in PREDICTOR.items()})
TIME_BASES = {'onset': observed.onset, 'start': lambda model, scene, distance: 0.0}


def followed(model, recording, n, time_base):
    """Return the Follower's Observation of the first ``n`` samples, or None if not started."""
    observed.onset = TIME_BASES[time_base]
    follower = observed.Follower()
    try:
        for t, state in zip(recording.truth.times[:n], recording.states[:n]):
            q = state[3:7] / np.linalg.norm(state[3:7]) if len(state) == 7 else (0, 0, 0, 1.0)
            follower.add(ObjectPose.of(RigidTransform.from_pose(state[:3], q), tuple(q),
                                       round(t * 1e9), 0), SETTINGS)
        if not follower.moving:
            return None
        scene = {o: ObjectPose.of(p, p.quaternion, 0, 0) for o, p in recording.frames.items()}
        return follower.observe(model, scene, 0)
    finally:
        observed.onset = TIME_BASES['onset']


def scores(model, recording, fraction):
    """Return {time base: (rest mm, end mm, |phase error|, right mode)} or None (not started)."""
    truth = recording.truth
    phases = (truth.times - truth.times[0]) / (truth.times[-1] - truth.times[0])
    at = np.column_stack([np.interp(ERROR_PHASES, phases, truth.states[:, k])
                          for k in range(truth.states.shape[1])])
    right = nearest_mode(model, recording.frames, ERROR_PHASES, at)
    n = int(round(fraction * len(truth.times)))
    out = {}
    for time_base in TIME_BASES:
        seen = followed(model, recording, n, time_base)
        if seen is None:
            return None
        mean = seen.model.predict(recording.frames, ERROR_PHASES)[0]
        rest, end = errors_after(mean, at, phases[n - 1])
        out[time_base] = (1e3 * rest, 1e3 * end, abs(seen.phase - phases[n - 1]),
                          float(np.argmax(seen.mode_weights) == right))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--tasks', nargs='+', default=list(REALISTIC_TASKS))
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--splits', type=int, default=30)
    ap.add_argument('--fractions', type=float, nargs='+', default=[0.1, 0.2, 0.3, 0.5])
    args = ap.parse_args()
    print('| task | observed | started | time base | rest [mm] | end [mm] | phase error | '
          'right mode |')
    print('|---|---:|---:|---|---:|---:|---:|---:|')
    for task in args.tasks:
        rows = {f: [] for f in args.fractions}
        for i in range(args.splits):
            split = realistic_split(task, seed=args.seed + i, n_test=1)
            demos = [r.demo() for r in split.train]
            model = calibrate_observation(
                TPProMP.fit(demos, n_components=COMPONENTS.get(task, 1)), demos)
            for f in args.fractions:
                rows[f].append(scores(model, split.test[0], f))
        for f, got in rows.items():
            started = [g for g in got if g is not None]
            for time_base in TIME_BASES if started else ():
                rest, end, phase, mode = np.mean([g[time_base] for g in started], axis=0)
                print(f'| {task} | {100 * f:.0f} % | {len(started)} / {len(got)} | {time_base} '
                      f'| {rest:.1f} | {end:.1f} | {phase:.3f} | {100 * mode:.0f} % |',
                      flush=True)


if __name__ == '__main__':
    main()
