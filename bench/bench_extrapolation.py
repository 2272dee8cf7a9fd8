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
Extrapolation benchmark (issue 2, TP-ProMP paper protocol).

TP-ProMP vs global ProMP with start/end via-points.

    .venv/bin/python bench/bench_extrapolation.py [--splits 100] [--seed 0] [--n-train 6]

Each split is synthetic.extrapolation_split_with_truth(seed_i, n_train=6):
6 training demos with both objects on the right half of the table (y < 0)
and one test scene with an object well inside the left half.  Split seeds
are seed, seed + 1, ..., seed + splits - 1.

Methods, both EM with the default Basis():
  TP-ProMP   TPProMP.fit on frames object_a / object_b, predict for the test
             scene's poses (no via-points).
  global     TPProMP.fit_global (one identity 'world' frame), conditioned on a
             start via-point at phase 0 and an end via-point at phase 1
             (std VIA_STD = 1 cm): baselines.ConditionedGlobalProMP.
             Via-point placement (the paper's heuristic): start = test
             object_a position + mean over training demos of (demo start -
             object_a position), end = test object_b position + mean of (demo
             end - object_b position); offsets in world axes, i.e. the objects'
             yaw is ignored, as a method without frames cannot use it.

Error: distance between the predicted mean and the test demo's noise-free
ground truth (not the noisy test demo), at 100 phases evenly spaced on [0, 1]
(truth linearly interpolated in phase from its 30 Hz samples, ~0.15 mm worst-case
interpolation error) plus phase 0.5 for "middle"; start = phase 0, end =
phase 1, average = mean over the 100 phases.  Millimetres, mean +/- SD over
splits.

Reference row "floor": the error of the test scene's true mean trajectory
(mean of --floor-samples noise-free demos drawn in the same scene), i.e. what
a perfect mean predictor scores given the per-demo variability of the task.

OPENBLAS_NUM_THREADS defaults to 1 here (not a timing benchmark; avoids
thread stalls on a busy machine); set it in the environment to override.
"""

import argparse
import os
from pathlib import Path
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')   # before numpy loads

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros.core import TPProMP  # noqa: E402
from tp_promp_ros.core import TPProMPError  # noqa: E402
from tp_promp_ros.core.demos import states_at  # noqa: E402
from tp_promp_ros.datasets.synthetic import extrapolation_split_with_truth  # noqa: E402
from tp_promp_ros.datasets.synthetic import pick_and_place_demo  # noqa: E402
from tp_promp_ros.evaluation.baselines import ConditionedGlobalProMP  # noqa: E402

N_PHASES = 100
VIA_STD = 0.01
TARGET_RATIO = 3.0


def errors_mm(pred, truth):
    """
    (start, middle, end, average) position errors in mm.

    Pred/truth rows = 100 phases then phase 0.5.
    """
    d = np.linalg.norm(pred - truth, axis=1) * 1e3
    traj, mid = d[:N_PHASES], d[N_PHASES]
    return traj[0], mid, traj[-1], traj.mean()


def run_split(seed, n_train, phases, floor_samples):
    """
    Return the errors of TP-ProMP, the global ProMP and the floor.

    Errors are (start, middle, end, average); the floor is None if floor_samples=0.
    """
    train, _test, truth = extrapolation_split_with_truth(seed=seed, n_train=n_train)
    truth_xyz = states_at(truth, phases)
    scene = truth.frames
    tp = TPProMP.fit(train)
    tp_mean, _ = tp.predict(scene, phases)
    gl_mean, _ = ConditionedGlobalProMP.fit(train, via_std=VIA_STD).predict(scene, phases)
    floor = None
    if floor_samples:
        rng = np.random.default_rng([seed, 1])
        true_mean = np.mean([states_at(pick_and_place_demo(rng, scene).truth, phases)
                             for _ in range(floor_samples)], axis=0)
        floor = errors_mm(true_mean, truth_xyz)
    return errors_mm(tp_mean, truth_xyz), errors_mm(gl_mean, truth_xyz), floor


def main():
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--splits', type=int, default=100,
                    help='number of random splits (default 100)')
    ap.add_argument('--seed', type=int, default=0, help='seed of the first split (default 0)')
    ap.add_argument('--n-train', type=int, default=6, help='training demos per split (default 6)')
    ap.add_argument(
        '--floor-samples', type=int, default=50,
        help='noise-free demos per test scene for the floor row (default 50, 0 = skip)')
    args = ap.parse_args()

    t0 = time.perf_counter()
    phases = np.concatenate([np.linspace(0.0, 1.0, N_PHASES), [0.5]])
    tp_err, gl_err, fl_err, failed = [], [], [], []
    for i in range(args.splits):
        seed = args.seed + i
        try:
            e_tp, e_gl, e_fl = run_split(seed, args.n_train, phases, args.floor_samples)
        except TPProMPError as e:
            failed.append((seed, f'{type(e).__name__}: {e}'))
            continue
        tp_err.append(e_tp)
        gl_err.append(e_gl)
        fl_err.append(e_fl)
    elapsed = time.perf_counter() - t0
    if not tp_err:
        raise SystemExit(f'every split failed, e.g. seed {failed[0][0]}: {failed[0][1]}')
    tp_err, gl_err = np.array(tp_err), np.array(gl_err)

    n = len(tp_err)
    print(
        f'# Extrapolation benchmark: {n} splits (seeds '
        f'{args.seed}..{args.seed + args.splits - 1}), '
        f'{args.n_train} training demos each, error vs noise-free truth at {N_PHASES} phases')
    print()
    print('| method | start [mm] | middle [mm] | end [mm] | average [mm] |')
    print('|---|---:|---:|---:|---:|')
    rows = [('TP-ProMP (EM, 2 frames, no via-points)', tp_err),
            (f'global ProMP + start/end via-points ({VIA_STD * 1e3:g} mm std)', gl_err)]
    if args.floor_samples:
        rows.append((f'floor: true mean of the test scene ({args.floor_samples} noise-free demos)',
                     np.array(fl_err)))
    for name, e in rows:
        cells = ' | '.join(f'{m:.1f} +/- {s:.1f}'
                           for m, s in zip(e.mean(axis=0), e.std(axis=0, ddof=1)))
        print(f'| {name} | {cells} |')
    print()
    ratio = gl_err[:, 3].mean() / tp_err[:, 3].mean()
    per_split = gl_err[:, 3] / tp_err[:, 3]
    print(
        f'ratio global / TP-ProMP, mean average error: {ratio:.2f}x (target >= '
        f'{TARGET_RATIO:g}x): '
        f'{"PASS" if ratio >= TARGET_RATIO else "MISS"}')
    print(f'per-split ratio: median {np.median(per_split):.2f}x, min {per_split.min():.2f}x; '
          f'TP-ProMP lower in {(per_split > 1).sum()}/{n} splits')
    if args.floor_samples:
        floor_avg = np.array(fl_err)[:, 3].mean()
        print(
            'best reachable ratio (global / floor average error): '
            f'{gl_err[:, 3].mean() / floor_avg:.2f}x'
        )
    print(f'OPENBLAS_NUM_THREADS={os.environ["OPENBLAS_NUM_THREADS"]}, '
          f'loadavg {tuple(round(x, 2) for x in os.getloadavg())}')
    if failed:
        print(f'failed splits ({len(failed)}):')
        for seed, msg in failed:
            print(f'  seed {seed}: {msg}')
    print(f'total runtime {elapsed:.1f} s ({elapsed / args.splits * 1e3:.0f} ms per split)')


if __name__ == '__main__':
    main()
