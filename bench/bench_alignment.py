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
TP-ProMP on DTW-aligned vs time-normalized demos with planted timing variation (issue 5).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_alignment.py [--splits 50] [--seed 0]
    [--n-train 8] [--warp 0.4]

Each split: ``n_train`` raw recordings from preprocess.recordings.raw_pick_and_place
(rests of 0.5-1.5 s before and after, 1 mm noise, 2 glitches each, objects in
the training half of the table) whose motions run through strong random time
warps (synthetic.time_warp with c1, c2 uniform in +-warp; the default
generator draws them in +-0.12).  The same recordings go through
preprocess.Pipeline twice, alignment='dtw' and alignment='normalize'
(everything else default: glitch repair, cropping, 0.08 s resampling,
3-sigma outliers) and TPProMP.fit (EM, default Basis) learns from each.

Held-out truth: a new scene (same region) and the generator's nominal motion
in it (synthetic.nominal_pick_place_motion: no keypoint jitter, mean lift,
nominal knot times), performed with
its own random warp over a random duration at 30 Hz, noise-free.  It is
preprocessed like a training demo of each set: resampled to 0.08 s, then
DTW-aligned onto that set's reference demo, or time-normalized.  Errors (mm,
mean +/- SD over splits) of each model's predicted mean for the new scene:
  timed   mean distance to the preprocessed truth at its phases: shape and timing.
  path    mean distance from the predicted mean (100 phases) to the truth's
          path (4000 points), whatever the timing: shape only.
  start, end  at phases 0 and 1.
  std     mean predicted position standard deviation sqrt(trace cov) over 100 phases.
"""

import argparse
from dataclasses import replace
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros.core import Demo  # noqa: E402
from tp_promp_ros.core import TPProMP  # noqa: E402
from tp_promp_ros.core.preprocess import align  # noqa: E402
from tp_promp_ros.core.preprocess import PAPER_DT  # noqa: E402
from tp_promp_ros.core.preprocess import Pipeline  # noqa: E402
from tp_promp_ros.core.preprocess import resample  # noqa: E402
from tp_promp_ros.datasets.recordings import raw_pick_and_place  # noqa: E402
from tp_promp_ros.datasets.synthetic import DEFAULT_CONFIG  # noqa: E402
from tp_promp_ros.datasets.synthetic import nominal_pick_place_motion  # noqa: E402
from tp_promp_ros.datasets.synthetic import pick_and_place_path  # noqa: E402
from tp_promp_ros.datasets.synthetic import pick_and_place_scene  # noqa: E402
from tp_promp_ros.datasets.synthetic import time_warp  # noqa: E402

N_PHASES = 100
DENSE = 4000
METHODS = ('dtw', 'normalize')
COLUMNS = ('timed', 'path', 'start', 'end', 'std')


def held_out(rng, config):
    """
    Return a new scene, its nominal motion and its dense path.

    With a random warp and duration, 30 Hz, noise-free.
    """
    frames = pick_and_place_scene(rng, 'train', 0, config)
    nominal = nominal_pick_place_motion(config)
    n = int(round(rng.uniform(*config.duration) * config.rate_hz)) + 1
    u = np.linspace(0.0, 1.0, n)
    s = time_warp(u, *rng.uniform(-config.warp, config.warp, 2))
    truth = Demo(
        np.arange(n) / config.rate_hz, pick_and_place_path(frames, s, nominal, config), frames,
        'held_out')
    return truth, pick_and_place_path(frames, np.linspace(0.0, 1.0, DENSE), nominal, config)


def errors_mm(model, reference, truth, dense, method):
    """
    Return (timed, path, start, end, std) in mm for one model.

    The truth preprocessed like its training set.
    """
    target = align([reference, resample(truth, PAPER_DT)], method, reference=0).demos[1]
    mean, _ = model.predict(truth.frames, target.phase)
    timed = np.linalg.norm(mean - target.states, axis=1)
    grid, cov = model.predict(truth.frames, np.linspace(0.0, 1.0, N_PHASES))
    path = np.sqrt(((grid[:, None, :] - dense[None]) ** 2).sum(axis=2).min(axis=1))
    std = np.sqrt(np.trace(cov, axis1=1, axis2=2))
    return np.array([timed.mean(), path.mean(), timed[0], timed[-1], std.mean()]) * 1e3


def run_split(seed, n_train, config):
    rng = np.random.default_rng(seed)
    raws = [r.raw for r in raw_pick_and_place(n_train, rng, 'train', n_glitches=2, config=config)]
    truth, dense = held_out(rng, config)
    out = {}
    for method in METHODS:
        result = Pipeline(alignment=method).run(raws)
        reference = result.demos[result.report.kept.index(result.report.reference)]
        out[method] = (errors_mm(TPProMP.fit(result.demos), reference, truth, dense,
                                 method), len(result.demos))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--splits', type=int, default=50, help='number of random splits (default 50)')
    ap.add_argument('--seed', type=int, default=0, help='seed of the first split (default 0)')
    ap.add_argument('--n-train', type=int, default=8,
                    help='training recordings per split (default 8)')
    ap.add_argument('--warp', type=float, default=0.4,
                    help='time-warp strength, < 0.5 (default 0.4)')
    args = ap.parse_args()
    config = replace(DEFAULT_CONFIG, warp=args.warp)

    t0 = time.perf_counter()
    err = {m: [] for m in METHODS}
    kept = {m: [] for m in METHODS}
    for i in range(args.splits):
        for m, (e, n) in run_split(args.seed + i, args.n_train, config).items():
            err[m].append(e)
            kept[m].append(n)
    elapsed = time.perf_counter() - t0
    err = {m: np.array(e) for m, e in err.items()}

    print(
        f'# TP-ProMP on DTW-aligned vs time-normalized demos: {args.splits} splits (seeds '
        f'{args.seed}..'
        f'{args.seed + args.splits - 1}), {args.n_train} raw recordings each, time warp '
        f'+-{args.warp:g}'
    )
    print()
    print('| training set | ' + ' | '.join(f'{c} [mm]' for c in COLUMNS) + ' | demos kept |')
    print('|---|' + '---:|' * (len(COLUMNS) + 1))
    for m, label in zip(METHODS, ('DTW-aligned', 'time-normalized')):
        cells = ' | '.join(f'{a:.1f} +/- {s:.1f}'
                           for a, s in zip(err[m].mean(axis=0), err[m].std(axis=0, ddof=1)))
        print(f'| {label} | {cells} | {np.mean(kept[m]):.1f} |')
    print()
    for k, name in ((0, 'timed'), (1, 'path')):
        d, t = err['dtw'][:, k], err['normalize'][:, k]
        diff = d - t
        se = diff.std(ddof=1) / np.sqrt(len(diff))
        verdict = 'PASS' if diff.mean() <= 2 * se else 'MISS'
        print(
            f'{name} error: DTW-aligned {d.mean():.2f} mm, time-normalized {t.mean():.2f} mm; '
            'paired difference '
            f'{diff.mean():+.2f} +/- {se:.2f} mm (SE); DTW lower in '
            f'{(diff < 0).sum()}/{len(diff)} splits; '
            f'DTW at least as good (not worse by > 2 SE): {verdict}')
    print(f'elapsed {elapsed:.1f} s')


if __name__ == '__main__':
    main()
