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
The learner's ``orientation`` default on realistic recordings: positions only (3-D) or 7-D.

    .venv/bin/python bench/bench_learner_orientation.py [--splits 20] [--seed 1000]
        [--tasks pick_place shooting sweeping pouring] [--two-components pouring]
        [--still-noise-deg 0] [--predict-calls 300]

The splits, the learner's new defaults (auto: fit_auto over its pipeline, as
bench_learner_defaults.py's core_split fits them) and the position error (mm,
on the recorded and the true clock) are bench_learner_defaults.py's.  Each
split is fit twice on the same training recordings:

  3-D   as the learner reads them with orientation false (positions only);
  7-D   as it reads them with orientation true: position + quaternion (x, y, z, w).
        Pouring's recordings carry the gripper's tracked orientation; the other
        tasks' are position-only, and their bags (write_recording_bags) carry the
        identity orientation, so the learner reads a constant identity quaternion
        for them (with --still-noise-deg d: the identity turned by a tracker
        noise of d degrees per axis and sample, drawn here).

Orientation error (degrees): the mean geodesic angle between the predicted and
the true gripper orientation at the 101 phases, averaged over the test
recordings (the truth: pouring's noise-free quaternions, the identity for the
other tasks), for the 7-D model's mean and for what the 3-D model's ~/path
carries: the constant default_orientation, the identity [0, 0, 0, 1]; and, for
reference, the best constant a user could have set by hand (the training
recordings' mean orientation, an oracle on the training data).

Mixture: the tasks given to --two-components are also fit with n_components 2
(as the learner's ``n_components: 2``), both ways.

Predictor side: on pouring's first split, the median time of
``model.predict(scene, phases)`` at 101 phases and of the node's per-update call
(``plan.predict_modes(scene)``, plan = ``model.at_phases(phases)`` built once) for
the 3-D and 7-D models of the same demos: the fixed defaults (auto false) and
the auto models.
"""

import argparse
from pathlib import Path
import sys
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# before numpy loads: OpenBLAS reads its thread count once, when numpy imports it
from tp_promp_ros import single_blas_thread  # noqa: E402,F401,I100
import numpy as np  # noqa: E402,I100
from bench_learner_defaults import (  # noqa: E402,I100,I202
    as_read, fit_new_defaults, learner_config, N_TEST, N_TRAIN, TASKS)

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])
DIMS = (3, 7)


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--splits', type=int, default=20, help='splits per task (default 20)')
    ap.add_argument('--seed', type=int, default=1000,
                    help='seed of the first split (default 1000)')
    ap.add_argument('--tasks', nargs='+', choices=TASKS, default=list(TASKS))
    ap.add_argument('--two-components', nargs='*', choices=TASKS, default=['pouring'],
                    help='tasks also fit with n_components 2 (default pouring)')
    ap.add_argument('--still-noise-deg', type=float, default=0.0,
                    help='tracker noise (deg per axis) on the identity orientation of the '
                         "position-only tasks (default 0: the bags' exact identity)")
    ap.add_argument('--predict-calls', type=int, default=300,
                    help='calls per predictor timing (default 300; 0 = no timing)')
    return ap.parse_args(argv)


def quaternions_of(recording, noise_deg=0.0, rng=None):
    """Return the recording's gripper quaternions (T, 4): its own, else the identity (+ noise)."""
    from tp_promp_ros.core.frames import quat_multiply
    from tp_promp_ros.datasets.synthetic import rotvec_to_quat

    if recording.dim == 7:
        return recording.states[:, 3:]
    q = np.tile(IDENTITY, (len(recording.times), 1))
    if noise_deg > 0.0:
        q = quat_multiply(q, rotvec_to_quat(rng.normal(0.0, np.radians(noise_deg), (len(q), 3))))
    return q


def as_read_7d(recording, noise_deg=0.0, rng=None):
    """Return a recording as the learner reads it with orientation true (7-D), stamps merged."""
    from tp_promp_ros.core.demos import Demo
    states = np.hstack([recording.states[:, :3], quaternions_of(recording, noise_deg, rng)])
    return Demo(recording.times, states, dict(recording.frames), recording.name)


def true_quaternions(recording, clock, z):
    """Return the noise-free gripper quaternions (len(z), 4) at phases z on ``clock``."""
    from tp_promp_ros.core.demos import states_at
    from tp_promp_ros.evaluation.learner_defaults import truth_of

    if recording.dim != 7:
        return np.tile(IDENTITY, (len(z), 1))
    return states_at(truth_of(recording, clock), z)[:, 3:]


def orientation_errors(predicted, recordings):
    """
    Clock -> mean geodesic angle (deg) to the truth over the recordings and phases.

    predicted: one (T, 4) array of quaternions per recording, evenly spaced in phase.
    """
    from tp_promp_ros.core.metrics import rotation_angle
    from tp_promp_ros.evaluation.learner_defaults import CLOCKS

    out = {}
    for clock in CLOCKS:
        angles = []
        for q, r in zip(predicted, recordings):
            q = q / np.linalg.norm(q, axis=1, keepdims=True)
            angles.append(rotation_angle(q, true_quaternions(r, clock,
                                                             np.linspace(0, 1, len(q)))).mean())
        out[clock] = float(np.degrees(np.mean(angles)))
    return out


def nearest_mode_errors(model, recordings, z):
    """
    Position (m) and orientation (deg) errors on the true clock of each recording's nearest mode.

    The mode of the mixture whose mean is nearest the truth in position (an oracle choice of
    mode, as an observed motion or the user would make it); orientation None for 3-D models.
    """
    from tp_promp_ros.evaluation.learner_defaults import path_error, truth_of

    pos, quats = [], []
    for r in recordings:
        truth = truth_of(r, 'true')
        errors = [(path_error(m.mean, truth), m.mean) for m in model.predict_modes(r.frames, z)]
        best = min(errors, key=lambda e: e[0])
        pos.append(best[0])
        quats.append(best[1][:, 3:])
    ori = orientation_errors(quats, recordings)['true'] if model.dim == 7 else None
    return {'pos': float(np.mean(pos)), 'ori': ori}


def mean_quaternion(quaternions):
    """Return the chordal mean (4,) of unit quaternions (N, 4), sign-invariant."""
    q = np.asarray(quaternions)
    return np.linalg.eigh(q.T @ q)[1][:, -1]


def split_row(split, seed, noise_deg, **fit_options):
    """
    Fit the new defaults 3-D and 7-D on a split's training recordings and score them.

    Returns, per dim, position errors (m, clock -> mean over the test recordings), fit time (s),
    auto's choice and (7-D) orientation errors (deg); those of the constant identity and the
    training mean orientation.
    """
    from tp_promp_ros.core.auto import PHASES
    from tp_promp_ros.evaluation.learner_defaults import recording_errors

    rng = np.random.default_rng(seed)
    sets = {3: [as_read(r) for r in split.train],
            7: [as_read_7d(r, noise_deg, rng) for r in split.train]}
    z = np.linspace(0.0, 1.0, PHASES)
    row = {}
    for dim, demos in sets.items():
        model, seconds, chosen = fit_new_defaults(demos, **fit_options)
        row[dim] = {'pos': recording_errors(model, split.test), 's': seconds, 'chosen': chosen}
        if dim == 7:
            row[7]['ori'] = orientation_errors(
                [model.predict(r.frames, z)[0][:, 3:] for r in split.test], split.test)
        if model.n_components > 1:
            row[dim]['nearest'] = nearest_mode_errors(model, split.test, z)
    n = len(split.test)
    row['identity'] = orientation_errors([np.tile(IDENTITY, (PHASES, 1))] * n, split.test)
    mean = mean_quaternion(np.vstack([d.states[:, 3:] for d in sets[7]]))
    row['train_mean'] = orientation_errors([np.tile(mean, (PHASES, 1))] * n, split.test)
    return row


def predict_times(split, calls):
    """
    Median seconds of model.predict and of plan.predict_modes for 3-D and 7-D models.

    Returns label -> dim -> (predict s, predict_modes s), the models fit on the split's
    training recordings with the fixed defaults (auto false) and with auto.
    """
    from tp_promp_ros.core.auto import PHASES, preprocess
    from tp_promp_ros.core.tppromp import TPProMP

    fixed = learner_config(auto=False)
    scene = split.test[0].frames
    z = np.linspace(0.0, 1.0, PHASES)
    sets = {3: [as_read(r) for r in split.train], 7: [as_read_7d(r) for r in split.train]}
    out = {'fixed (auto false)': {}, 'auto': {}}
    for dim, demos in sets.items():
        models = {'fixed (auto false)': TPProMP.fit(preprocess(fixed.pipeline(), demos)[0],
                                                    basis=fixed.basis(),
                                                    frames=fixed.frame_set()),
                  'auto': fit_new_defaults(demos)[0]}
        for label, model in models.items():
            plan = model.at_phases(z)
            out[label][dim] = tuple(median_seconds(f, calls) for f in (
                lambda: model.predict(scene, z), lambda: plan.predict_modes(scene)))
    return out


def median_seconds(f, calls):
    f()  # warm up
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def paired(a, b):
    """Return 'mean(a) / mean(b) +- the standard error of the paired differences / mean(b)'."""
    a, b = np.asarray(a), np.asarray(b)
    se = (a - b).std(ddof=1) / np.sqrt(a.size) if a.size > 1 else np.nan
    return f'{a.mean() / b.mean():.3f} +- {se / b.mean():.3f}'


def chosen_counts(rows, dim):
    counts = {}
    for r in rows:
        counts[r[dim]['chosen']] = counts.get(r[dim]['chosen'], 0) + 1
    return ', '.join(f'{c} x{k}' for c, k in sorted(counts.items(), key=lambda kv: -kv[1]))


def report(runs, args):
    from tp_promp_ros.evaluation.learner_defaults import CLOCKS

    print()
    print(f'{args.splits} splits per task from seed {args.seed} ({N_TRAIN} training, {N_TEST} '
          "test recordings); the learner's new defaults (auto) fit positions only (3-D) and "
          f'7-D; still-noise {args.still_noise_deg:g} deg. Position error (mm, mean over '
          'splits) on the recorded / true clock; 7-D / 3-D ratio +- the standard error of the '
          'paired split differences (true clock):')
    print()
    print('| task | C | 3-D pos [mm] rec / true | 7-D pos [mm] rec / true | 7-D / 3-D (true) |')
    print('|---|---:|---:|---:|---:|')
    for (task, c), rows in runs.items():
        p = {d: {k: 1e3 * np.mean([r[d]['pos'][k] for r in rows]) for k in CLOCKS} for d in DIMS}
        true = {d: [r[d]['pos']['true'] for r in rows] for d in DIMS}
        print(f'| {task} | {c} | {p[3]["recorded"]:.1f} / {p[3]["true"]:.1f} '
              f'| {p[7]["recorded"]:.1f} / {p[7]["true"]:.1f} | {paired(true[7], true[3])} |')
    print()
    print('Orientation error (deg, mean geodesic angle over phases, test recordings and '
          "splits) on the recorded / true clock: the 7-D model's mean; the 3-D path's constant "
          'identity (default_orientation); the training mean as a hand-set constant (oracle):')
    print()
    print('| task | C | 7-D model | 3-D + identity | 3-D + training-mean constant |')
    print('|---|---:|---:|---:|---:|')
    for (task, c), rows in runs.items():
        o = {k: {clock: np.mean([(r[7]['ori'] if k == 7 else r[k])[clock] for r in rows])
                 for clock in CLOCKS} for k in (7, 'identity', 'train_mean')}
        print(f'| {task} | {c} | ' + ' | '.join(
            f'{o[k]["recorded"]:.1f} / {o[k]["true"]:.1f}' for k in (7, 'identity', 'train_mean'))
            + ' |')
    mixtures = {key: rows for key, rows in runs.items() if 'nearest' in rows[0][3]}
    if mixtures:
        print()
        print('Mixtures, each test recording scored on its nearest mode (an oracle choice of '
              'mode; true clock): position error (mm) 3-D / 7-D, orientation error (deg) of the '
              '7-D mode:')
        print()
        print('| task | C | 3-D pos [mm] | 7-D pos [mm] | 7-D / 3-D | 7-D ori [deg] |')
        print('|---|---:|---:|---:|---:|---:|')
        for (task, c), rows in mixtures.items():
            p3, p7 = ([r[d]['nearest']['pos'] for r in rows] for d in DIMS)
            print(f'| {task} | {c} | {1e3 * np.mean(p3):.1f} | {1e3 * np.mean(p7):.1f} '
                  f'| {paired(p7, p3)} | {np.mean([r[7]["nearest"]["ori"] for r in rows]):.1f} |')
    print()
    print('Fit time (s, mean per split) and what auto chose (preprocessing / frames / n_rbf, '
          'count over splits):')
    print()
    print('| task | C | fit 3-D / 7-D [s] | 7-D / 3-D | same choice [splits] | chosen 3-D '
          '| chosen 7-D |')
    print('|---|---:|---:|---:|---:|---|---|')
    for (task, c), rows in runs.items():
        s3, s7 = (np.mean([r[d]['s'] for r in rows]) for d in DIMS)
        same = sum(r[3]['chosen'] == r[7]['chosen'] for r in rows)
        print(f'| {task} | {c} | {s3:.2f} / {s7:.2f} | {s7 / s3:.2f} | {same} / {len(rows)} '
              f'| {chosen_counts(rows, 3)} | {chosen_counts(rows, 7)} |')


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from tp_promp_ros.datasets.realistic import realistic_split

    runs = {}
    t_start = time.perf_counter()
    for task in args.tasks:
        for c in (1, 2) if task in args.two_components else (1,):
            t0 = time.perf_counter()
            rows = runs[(task, c)] = []
            for s in range(args.splits):
                split = realistic_split(task, args.seed + s, N_TRAIN, N_TEST)
                rows.append(split_row(split, args.seed + s, args.still_noise_deg,
                                      **({'n_components': c} if c > 1 else {})))
                r = rows[-1]
                print(f'{task} C={c} split {s}: pos true 3-D {1e3 * r[3]["pos"]["true"]:.1f} / '
                      f'7-D {1e3 * r[7]["pos"]["true"]:.1f} mm; ori 7-D '
                      f'{r[7]["ori"]["true"]:.1f} / identity {r["identity"]["true"]:.1f} deg; '
                      f'fit {r[3]["s"]:.1f} / {r[7]["s"]:.1f} s', flush=True)
            print(f'{task} C={c}: {time.perf_counter() - t0:.0f} s', flush=True)
    print(f'all fits: {time.perf_counter() - t_start:.0f} s')
    report(runs, args)
    if args.predict_calls:
        split = realistic_split('pouring', args.seed, N_TRAIN, N_TEST)
        print()
        print(f'Predictor side, pouring split seed {args.seed}: median of {args.predict_calls} '
              'calls (ms), 101 phases, one scene:')
        print()
        print('| models | predict 3-D / 7-D [ms] | 7-D / 3-D | plan.predict_modes 3-D / 7-D [ms] '
              '| 7-D / 3-D |')
        print('|---|---:|---:|---:|---:|')
        for label, t in predict_times(split, args.predict_calls).items():
            print(f'| {label} | {1e3 * t[3][0]:.2f} / {1e3 * t[7][0]:.2f} '
                  f'| {t[7][0] / t[3][0]:.2f} | {1e3 * t[3][1]:.2f} / {1e3 * t[7][1]:.2f} '
                  f'| {t[7][1] / t[3][1]:.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
