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
Issue 4 must-show figures.

Multi-modal pouring (mixture over weights), shooting and sweeping (paired frames).

    .venv/bin/python bench/eval_issue4.py [--splits 100] [--seed 0]
        [--task all|pouring|shooting|sweeping] [--n-train N] [--warp W]

Each split is synthetic_tasks.task_split(task, seed_i, N_TRAIN[task]): pouring
16 training demos (8 per mode), shooting 8, sweeping 8 demos each plus one
copy rotated about the dustpan's vertical axis; split seeds
are seed, seed + 1, ..., seed + splits - 1; train and test scenes are drawn
from the same table.  Errors compare a predicted mean with the held-out
demo's noise-free truth at 101 phases evenly spaced on [0, 1] (truth
interpolated in phase from its 30 Hz samples, quaternions renormalised) and
are averaged over those phases; the tables give mean +/- SD over splits.

Pouring (7-D, TPProMP.fit(train, n_components=2)):
  clustering   fraction of training demos whose component (train_labels)
               matches their true mode (left / right), under the best label
               permutation; beside it the point-estimate + GMM baseline of
               Ewerton et al. 2015 (mixture.point_estimate_gmm_labels on the
               same stacked frame-local trajectories).
  best mode    the predicted mode closest to the truth (smallest average
               quaternion distance, the paper's rule): quaternion distance
               min(|q1 - q2|, |q1 + q2|), position error (mm), rotation angle (deg).
  via-point    condition on the truth's position at phase 0.5 (mid-pour,
               std 15 mm); correct if the component with the largest weight
               afterwards pours from the test demo's side of the cup (each
               component's side: the sign of y of its cup-frame mean at
               phase 0.5, in the test scene); beside it the same check
               without the via-point (the heavier component, ~50% by chance).
Shooting and sweeping (3-D): average position error (mm) of TPProMP.fit with
object-only frames vs TPProMP.fit(paired_frames=True, up=+z), the reduction
1 - paired / object-only of the split-averaged errors, and the frames chosen.
--warp overrides every task's time-warp strength (default 0.12: the warp
shifts mid-demo progress by up to +-0.038 in phase) to measure how much the
demos' timing variability costs.
"""

import argparse
from collections import Counter
import dataclasses
import itertools
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros.core import TPProMP  # noqa: E402
from tp_promp_ros.core import TPProMPError  # noqa: E402
from tp_promp_ros.core import ViaPoint  # noqa: E402
from tp_promp_ros.core.demos import states_at  # noqa: E402
from tp_promp_ros.core.frame_sets import frame_trajectories  # noqa: E402
from tp_promp_ros.core.metrics import position_distance  # noqa: E402
from tp_promp_ros.core.metrics import quaternion_distance  # noqa: E402
from tp_promp_ros.core.metrics import rotation_angle  # noqa: E402
from tp_promp_ros.core.mixture import point_estimate_gmm_labels  # noqa: E402
from tp_promp_ros.datasets.synthetic_tasks import POUR_LEFT  # noqa: E402
from tp_promp_ros.datasets.synthetic_tasks import POUR_RIGHT  # noqa: E402
from tp_promp_ros.datasets.synthetic_tasks import task_config  # noqa: E402
from tp_promp_ros.datasets.synthetic_tasks import task_split  # noqa: E402

PHASES = np.linspace(0.0, 1.0, 101)
POUR_PHASE = 0.5
VIA_STD = 0.015
UP = (0.0, 0.0, 1.0)
TARGETS = {'clustering': 0.95, 'quaternion': 0.15, 'via': 0.95, 'reduction': 0.20}
N_TRAIN = {'pouring': 16, 'shooting': 8, 'sweeping': 8}
SPLIT_OPTIONS = {'pouring': {}, 'shooting': {}, 'sweeping': {'n_augment': 1}}


def clustering_accuracy(labels, truth):
    """Fraction of labels equal to the truth under the best one-to-one relabelling."""
    labels, truth = np.asarray(labels), np.asarray(truth)
    k = max(labels.max(), truth.max()) + 1
    return max(np.mean(np.array(p)[labels] == truth) for p in itertools.permutations(range(k)))


def stacked_trajectories(model, demos):
    """Return the frame-local stacked trajectories the model was fit on: [(phases, (T, D*R))]."""
    return frame_trajectories(demos, model.frames, model.up)


def pose_errors(mean, truth):
    """(quaternion distance, position error mm, rotation angle deg), averaged over phases."""
    return (quaternion_distance(mean[:, 3:], truth[:, 3:]).mean(),
            1e3 * position_distance(mean[:, :3], truth[:, :3]).mean(),
            np.degrees(rotation_angle(mean[:, 3:], truth[:, 3:])).mean())


def component_sides(model, scene):
    """
    Per component.

    The pouring mode (left / right of the cup) of its cup-frame mean at the pour phase.
    """
    k = model.frame_names.index('cup')
    sides = []
    for c in range(model.n_components):
        means, _ = model.predict_frames(scene, [POUR_PHASE], component=c)
        y = scene['cup'].to_local(means[0, k, :3])[1]
        sides.append(POUR_LEFT if y > 0 else POUR_RIGHT)
    return np.array(sides)


def run_pouring(seed, n_train, config):
    sp = task_split('pouring', seed, n_train, config=config)
    scene = sp.truth.frames
    truth = states_at(sp.truth, PHASES)
    model = TPProMP.fit(sp.train, n_components=2)
    baseline = point_estimate_gmm_labels(stacked_trajectories(model, sp.train), model.basis, 2)
    modes = model.predict_modes(scene, PHASES)
    norm_err = max(np.abs(np.linalg.norm(m.mean[:, 3:], axis=1) - 1).max() for m in modes)
    best = min((pose_errors(m.mean, truth) for m in modes), key=lambda e: e[0])
    sides = component_sides(model, scene)
    via = ViaPoint(POUR_PHASE, states_at(sp.truth, [POUR_PHASE])[0, :3], std=VIA_STD)
    cond = model.condition(scene, [via])
    if cond.n_components != model.n_components:
        raise TPProMPError(
            f'conditioning changed the number of modes: {model.n_components} -> '
            f'{cond.n_components}'
        )
    return {
        'clustering': clustering_accuracy(model.train_labels, sp.train_modes),
        'baseline': clustering_accuracy(baseline, sp.train_modes),
        'best': best,
        'top_after_via': pose_errors(cond.predict(scene, PHASES)[0], truth),
        'via': float(sides[np.argmax(cond.mixture_weights)] == sp.test_mode),
        'no_via': float(sides[np.argmax(model.mixture_weights)] == sp.test_mode),
        'norm_err': norm_err,
    }


def run_aiming(task, seed, n_train, config):
    sp = task_split(task, seed, n_train, config=config, **SPLIT_OPTIONS[task])
    truth = states_at(sp.truth, PHASES)
    objects = TPProMP.fit(sp.train)
    paired = TPProMP.fit(sp.train, paired_frames=True, up=UP)
    err = [
        1e3 * position_distance(m.predict(sp.truth.frames, PHASES)[0], truth).mean()
        for m in (objects, paired)
    ]
    return {'objects': err[0], 'paired': err[1], 'frames': ', '.join(paired.frame_names)}


def pm(x, fmt='.3f', scale=1.0):
    x = scale * np.asarray(x, dtype=float)
    return f'{x.mean():{fmt}} +/- {x.std(ddof=1) if len(x) > 1 else 0.0:{fmt}}'


def check(ok):
    return 'PASS' if ok else 'FAIL'


def report_pouring(rows, n_train):
    get = lambda k: np.array([r[k] for r in rows])   # noqa: E731
    best, via_err = get('best'), get('top_after_via')
    print(
        f'## Pouring: {len(rows)} splits, {n_train} training demos (2 modes), '
        'TPProMP.fit(n_components=2)'
    )
    print()
    print('| figure | TP-ProMP mixture | baseline | target |')
    print('|---|---:|---:|---|')
    print(f'| clustering accuracy of training demos [%] | {pm(get("clustering"), ".1f", 100)} | '
          f'{pm(get("baseline"), ".1f", 100)} (point estimate + GMM) | >= 95 '
          f'{check(get("clustering").mean() >= TARGETS["clustering"])} |')
    print(f'| best mode: quaternion distance | {pm(best[:, 0])} | | <= 0.15 '
          f'{check(best[:, 0].mean() <= TARGETS["quaternion"])} |')
    print(f'| best mode: position error [mm] | {pm(best[:, 1], ".1f")} | | |')
    print(f'| best mode: rotation angle [deg] | {pm(best[:, 2], ".1f")} | | |')
    print(
        f'| via-point at phase {POUR_PHASE} ({VIA_STD * 1e3:g} mm): top mode = true mode [%] | '
        f'{100 * get("via").mean():.1f} | {100 * get("no_via").mean():.1f} (no via-point) | >= 95 '
        f'{check(get("via").mean() >= TARGETS["via"])} |')
    print(f'| top mode after via-point: quaternion distance / position [mm] / angle [deg] | '
          f'{pm(via_err[:, 0])} / {pm(via_err[:, 1], ".1f")} / {pm(via_err[:, 2], ".1f")} | | |')
    print()
    print(f'max | |q| - 1 | over predicted modes: {get("norm_err").max():.2e}')
    print()


def report_aiming(task, rows, n_train):
    obj = np.array([r['objects'] for r in rows])
    par = np.array([r['paired'] for r in rows])
    reduction = 1.0 - par.mean() / obj.mean()
    extra = ' (+ 1 rotated copy each)' if SPLIT_OPTIONS[task].get('n_augment') else ''
    print(f'## {task.capitalize()}: {len(rows)} splits, {n_train} training demos{extra}')
    print()
    print('| frames | average position error [mm] |')
    print('|---|---:|')
    print(f'| object-only | {pm(obj, ".1f")} |')
    print(f'| paired-object frame selection | {pm(par, ".1f")} |')
    print()
    print(
        f'reduction: {100 * reduction:.1f} % (target >= 20 %: '
        f'{check(reduction >= TARGETS["reduction"])}); '
        f'per split {pm(1 - par / obj, ".1f", 100)} %; paired frames better in '
        f'{int(np.sum(par < obj))}/{len(rows)} splits')
    print('frames chosen: ' + '; '.join(f'{k}: {v}'
                                        for k, v in Counter(r['frames']
                                                            for r in rows).most_common()))
    print()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--splits', type=int, default=100, help='random splits per task (default 100)')
    ap.add_argument('--seed', type=int, default=0, help='seed of the first split (default 0)')
    ap.add_argument('--task', choices=('all', 'pouring', 'shooting', 'sweeping'), default='all')
    defaults = ', '.join(f'{k} {v}' for k, v in N_TRAIN.items())
    ap.add_argument('--n-train', type=int, default=None,
                    help=f'training demos per split (default: {defaults})')
    ap.add_argument('--warp', type=float, default=None,
                    help='time-warp strength of every task (default 0.12)')
    args = ap.parse_args(argv)
    tasks = ('pouring', 'shooting', 'sweeping') if args.task == 'all' else (args.task,)
    t_all = time.perf_counter()
    warp = '' if args.warp is None else f', time warp {args.warp:g}'
    print(
        f'# Issue 4 evaluation: seeds {args.seed}..{args.seed + args.splits - 1}{warp}, errors vs '
        'noise-free '
        f'truth at {len(PHASES)} phases, mean +/- SD over splits')
    print()
    for task in tasks:
        t0 = time.perf_counter()
        config = task_config(task)
        n_train = args.n_train or N_TRAIN[task]
        if args.warp is not None:
            config = dataclasses.replace(config, warp=args.warp)
        rows, failed = [], []
        for i in range(args.splits):
            seed = args.seed + i
            try:
                rows.append(run_pouring(seed, n_train, config) if task == 'pouring'
                            else run_aiming(task, seed, n_train, config))
            except TPProMPError as e:
                failed.append(f'seed {seed}: {type(e).__name__}: {e}')
        if not rows:
            raise SystemExit(f'{task}: every split failed, e.g. {failed[0]}')
        (report_pouring(rows, n_train) if task == 'pouring' else report_aiming(
            task, rows, n_train))
        if failed:
            print(f'{len(failed)} split(s) failed: ' + '; '.join(failed[:3]))
            print()
        print(f'({task}: {time.perf_counter() - t0:.1f} s)')
        print()
    print(f'total {time.perf_counter() - t_all:.1f} s')


if __name__ == '__main__':
    main()
