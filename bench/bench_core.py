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
Core speed benchmark.

EM fit, predict, condition + predict, against movement_primitives and the flop limit.

    .venv/bin/python bench/bench_core.py [--shape NxT ...] [--threads N] [--repeats R]
        [--fit-repeats F] [--ref-fit-repeats G] [--stop-shapes NxT,...] [--seed S]

Jobs, per shape N x T (N synthetic pick-and-place demos with 2 distractors, so
4 frames, exactly T samples each at 30 Hz -- the duration is fixed at
(T - 1) / 30 s, the time warp still varies -- 3-D positions, default Basis():
21 RBF + polynomial up to order 3, K = 25, p = 4 frames x 3 x 25 = 300 weights):
fit (TPProMP.fit, EM), predict at 23 and 100 phases, condition on one world
via-point (std 1 cm) + predict at 23 and 100 phases: through a prediction plan
held for the phases (``plan = model.at_phases(z)``, then ``plan.predict(scene)``
and ``plan.condition(scene, [via]).predict(scene)``, as a node predicting at
fixed phases does) and in one shot (``model.predict(scene, z)``,
``model.condition(scene, [via]).predict(scene, z)``: the plan built every
call).  Each call is in the next of N_SCENES scenes (the objects moved, as the
node sees them) and nothing else is kept between calls.
Default shapes: 6x23 (the size of recorded demos after preprocessing) and 10x100.

Reference, in the same process: movement_primitives.promp.ProMP with 25
weights per dimension on the same demos' stacked 12-D frame-local
trajectories -- its EM `imitate`, mean_trajectory + var_trajectory, and
condition_position on the via-point mapped into all 4 frames + mean/var.  (Its
predict gives per-dim variances of the 12 local dims only; ours also maps to
the world and fuses the frames into full 3x3 covariances.)

Flops are counted from the algorithm's shapes (formulas in `fit_flops`,
`predict_flops`, `condition_flops`), not measured.  For predict and condition
they are the textbook cost of the job from scratch: the frames' marginals at
the phases from the weight covariance, the map to the world, the product of
Gaussians, and for conditioning the Kalman update including the (p, p)
covariance downdate.  The plan rows skip part of that arithmetic (a plan holds
its per-phase marginals; plan.condition leaves cov - Y^T Y unformed), so a
ratio below 1 is possible.  The peak is the best rate of a 512 x 512 numpy
matmul probe, measured at the start and at the end of the run; "x peak" is
time / (flops / peak).

Per shape, the leave-one-demo-out fits are run once cold and once warm-started
from the full fit (``TPProMP.fit(fold, init=full.promp)``), with their total
time and largest prediction difference.

The stopping check fits each of --stop-shapes with the default tolerance and
with 500 iterations (tol=0), and prints the largest difference of the
predicted world mean and standard deviation at 100 phases (metres).

Realistic shape (--realistic N, default 6; 0 skips): N realistic pick-and-place
recordings (datasets/realistic.py at 20 - 30 samples, every demo at phases of
its own, tracker noise; positions only), frames 'all' (2 objects: 4 frames),
21 RBFs (K = 25, p = 300), seeds --seed .. --seed + 4, one fit each per
repeat; the baseline in the same process is the synthetic N x 23 fit (one
phase set, 4 frames, the same K): the same size, easier data.  Its stopping
check compares each fit with 500 iterations.

Timings are medians over repeats (min beside it); PASS/MISS against the
issue's targets is judged on the median.  --threads N sets
OPENBLAS_NUM_THREADS before numpy loads.  The process keeps its freed memory
as the nodes do (tp_promp_ros.freed_memory): otherwise a realistic fit's
300 x 300 arrays come back from the kernel page by page, 1200 - 2500 page
faults and 3 - 7 ms of system time per fit; --plain-malloc measures with
glibc's default thresholds instead (the figures before 2026-12-24).
"""

import argparse
import dataclasses
import itertools
import os
from pathlib import Path
import sys
import time


def _threads_arg(argv):
    for i, a in enumerate(argv):
        if a == '--threads' and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith('--threads='):
            return a.split('=', 1)[1]
    return None


# Must happen before numpy (and its OpenBLAS) is loaded.
_THREADS = _threads_arg(sys.argv[1:])
if _THREADS is not None:
    if 'numpy' in sys.modules:
        raise SystemExit('bench_core: numpy was imported before --threads could take effect')
    os.environ['OPENBLAS_NUM_THREADS'] = _THREADS

import numpy as np  # noqa: E402
import scipy  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros.core import TPProMP  # noqa: E402
from tp_promp_ros.core import ViaPoint  # noqa: E402
from tp_promp_ros.core.frame_sets import frame_trajectories  # noqa: E402
from tp_promp_ros.datasets.realistic import REALISTIC, realistic_recordings  # noqa: E402
from tp_promp_ros.datasets.synthetic import DEFAULT_CONFIG  # noqa: E402
from tp_promp_ros.datasets.synthetic import pick_and_place  # noqa: E402
from tp_promp_ros.datasets.synthetic import pick_and_place_scene  # noqa: E402
from tp_promp_ros.freed_memory import keep_freed_memory  # noqa: E402

N_DISTRACTORS, RATE_HZ, VIA_STD, D = 2, 30.0, 0.01, 3
N_SCENES = 64
PREDICT_PHASES = (23, 100)
STOP_ITER = 500
PROBE_N = 512
#: The issue's targets: median time (ms) per job, and the least speed-up over movement_primitives.
TARGET_MS = {
    ('fit', '6x23'): 60.0,
    ('fit', '10x100'): 150.0,
    ('fit', 'realistic'): 40.0,
    ('predict', 23): 0.1,
    ('predict', 100): 0.5,
    ('condition', 23): 0.5,
    ('condition', 100): 0.5
}
TARGET_SPEEDUP = {('fit', '6x23'): 50.0}
TARGET_PEAK_RATIO = 3.0  # predict and condition + predict, x their flop count at peak


def timings(fn, repeats, warmup=1):
    """Seconds per call over `repeats` calls (after `warmup` untimed calls)."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return np.array(out)


def peak_flops(repeats=20):
    """Best rate (flop/s) of an n x n matmul, one call per repeat."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((2, PROBE_N, PROBE_N))
    return 2.0 * PROBE_N ** 3 / timings(lambda: a @ b, repeats).min()


def parse_shape(text):
    try:
        n, t = (int(x) for x in text.lower().split('x'))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'shape must be N_DEMOSxN_SAMPLES, e.g. 6x23, got {text!r}') from None
    if n < 2 or t < 2:
        raise argparse.ArgumentTypeError(f'shape needs >= 2 demos of >= 2 samples, got {text!r}')
    return n, t


def shape_demos(n, t, seed):
    cfg = dataclasses.replace(DEFAULT_CONFIG, rate_hz=RATE_HZ, duration=((t - 1) / RATE_HZ,) * 2)
    demos = pick_and_place(n, seed=seed, n_distractors=N_DISTRACTORS, config=cfg)
    assert all(d.states.shape == (t, D) for d in demos), [d.states.shape for d in demos]
    return demos


# -- flop counts (multiply and add counted separately) --------------------------------------
def fit_flops(N, G, T_total, M, K, n_iter, check_phases=101):
    """
    EM fit.

    Setup (statistics, ridge weights, prior) + n_iter iterations; returns (fit, full iteration).

    A full iteration: cov factor + inverse (potrf + potri, p^3), per distinct phase set G the
    posterior precision's factor + inverse (p^3) and S H (2 p^2 K), the mean step's LU solve
    (2 p^3 / 3), per demo the posterior mean, residual products and scatter (~6 p^2), and the
    prediction check at 101 phases (2 * 101 * M * K^2).  The first iteration starts from the
    prior's block-diagonal mode: the same on M blocks of K x K (~(4 + 3 G) M K^3) plus ~6 N p^2.
    """
    p = M * K
    setup = 2 * T_total * K * (K + M) + N * (2 * K ** 3 / 3 + 2 * K * K * M) + 2 * N * p * p
    shared = 6 * N * p * p + 2 * G * p * p + 2 * check_phases * M * K * K
    full = (1 + G) * p ** 3 + G * 2 * p * p * K + 2 * p ** 3 / 3 + shared
    first = (4 + 3 * G) * M * K ** 3 + shared
    return setup + first + (n_iter - 1) * full, full


def predict_flops(T, R, K):
    """
    Predict from scratch.

    Per phase the frames' means (2 K M) and covariance blocks (packed, 2 K (K + 1) / 2 per block
    entry d <= e), map to the world (4 D^3 + 2 D^2 per frame), the frames' precisions and the fused
    inverse (~D^3 each) and the fused mean.
    """
    M = R * D
    pairs = K * (K + 1) // 2
    return T * (2 * K * M + 2 * pairs * R * D * (D + 1) // 2 + R *
                (5 * D**3 + 4 * D * D) + D**3 + 2 * D * D)


def condition_flops(R, K, n_via=1):
    """
    Kalman update on n = n_via * R * D observed scalars.

    H cov (2 n K p), H cov H^T (2 n^2 K), Cholesky (n^3 / 3), the triangular solve (n^2 p), the
    mean (2 n p) and the covariance downdate cov - Y^T Y (p^2 n, symmetric).
    """
    p = R * D * K
    n = n_via * R * D
    return 2 * n * K * p + 2 * n * n * K + n ** 3 / 3 + n * n * p + 2 * n * p + p * p * n


# -- the reference --------------------------------------------------------------------------
def reference_fit(RefProMP, Ts, Ys, K, store):
    """
    movement_primitives' EM imitate, counting its M-steps.

    Appends (model, iterations) to store.
    """
    ref = RefProMP(n_dims=Ys.shape[2], n_weights_per_dim=K)
    count = [0]
    inner = ref._maximization

    def counted(*a, **kw):
        count[0] += 1
        return inner(*a, **kw)
    ref._maximization = counted
    ref.imitate(Ts.copy(), Ys)          # imitate normalises its time arrays in place
    store.append((ref, count[0]))


def bench_shape(shape, args, RefProMP):
    """
    Every job on one shape.

    Returns rows (job, key, ours seconds, mp seconds, flops, iterations).
    """
    n, t = shape
    name = f'{n}x{t}'
    demos = shape_demos(n, t, args.seed)
    rng = np.random.default_rng(args.seed + 1)
    scene = pick_and_place_scene(rng, 'any', N_DISTRACTORS, DEFAULT_CONFIG)
    models = []
    t_fit = timings(lambda: models.append(TPProMP.fit(demos)), args.fit_repeats)
    model = models[-1]
    R, K = model.n_frames, model.basis.n_features
    n_iter = model.summary['n_iter']
    distinct = len({d.phase.tobytes() for d in demos})  # demos at the same phases share S_n
    flops_fit, per_iter = fit_flops(n, distinct, n * t, R * D, K, n_iter)
    print(
        f'\n## shape {name}: {n} demos x {t} samples, {R} frames, {model.promp.n_weights} stacked '
        'weights; '
        f'{distinct} distinct phase set(s); EM {n_iter} iterations '
        f'(converged={model.summary["converged"]}), '
        f'{per_iter / 1e6:.0f} MFLOP per full iteration (the first, block-diagonal one much '
        'less), '
        f'{flops_fit / 1e6:.0f} MFLOP per fit')

    print(leave_one_out(demos, model, scene))

    names = model.frame_names
    Ys = np.stack([s for _, s in frame_trajectories(demos, names)])
    Ts = np.stack([d.phase for d in demos])
    refs = []
    t_ref_fit = timings(lambda: reference_fit(RefProMP, Ts, Ys, K, refs), args.ref_fit_repeats,
                        warmup=0)
    ref, ref_iter = refs[-1]
    print(
        f'reference: movement_primitives ProMP, {Ys.shape[2]} dims x {K} weights (normalised RBF '
        'only), '
        f'imitate {ref_iter} iterations')
    rows = [(f'EM fit {name}', ('fit', name), t_fit, t_ref_fit, flops_fit,
             f'{n_iter} / {ref_iter}')]

    mean_mid = model.predict(scene, [0.5])[0][0]
    via_pos = mean_mid + np.array([0.02, -0.01, 0.01])
    vp = ViaPoint(0.5, via_pos, std=VIA_STD)
    poses = [scene[f] for f in names]
    y_local = np.concatenate([p.to_local(via_pos) for p in poses])
    y_cov = np.zeros((len(y_local), len(y_local)))
    for r, p in enumerate(poses):
        y_cov[3 * r:3 * r + 3, 3 * r:3 * r + 3] = p.cov_to_local(VIA_STD ** 2 * np.eye(3))
    scenes = itertools.cycle(
        [scene] + [pick_and_place_scene(rng, 'any', N_DISTRACTORS, DEFAULT_CONFIG)
                   for _ in range(N_SCENES - 1)])

    def in_next_scene(job):
        s = next(scenes)
        return job(s)
    for T in PREDICT_PHASES:
        z = np.linspace(0.0, 1.0, T)
        plan = model.at_phases(z)
        t_ref_pred = timings(lambda: (ref.mean_trajectory(z), ref.var_trajectory(z)),
                             max(args.repeats // 4, 5))
        for label, key, job in (
            ('predict', ('predict', T), lambda s: plan.predict(s)),
            ('predict, one shot', ('predict once', T), lambda s: model.predict(s, z)),
        ):
            rows.append((f'{label} {T} phases ({name} model)', key,
                         timings(lambda: in_next_scene(job), args.repeats), t_ref_pred,
                         predict_flops(T, R, K), ''))

        def ref_cond():
            c = ref.condition_position(y_local, y_cov, t=0.5, t_max=1.0)
            return c.mean_trajectory(z), c.var_trajectory(z)
        t_ref_cond = timings(ref_cond, max(args.repeats // 4, 5))
        for label, key, job in (
            ('condition + predict', ('condition', T),
             lambda s: plan.condition(s, [vp]).predict(s)),
            ('condition + predict, one shot', ('condition once', T),
             lambda s: model.condition(s, [vp]).predict(s, z)),
        ):
            rows.append((f'{label} {T} phases ({name} model)', key,
                         timings(lambda: in_next_scene(job), args.repeats), t_ref_cond,
                         condition_flops(R, K) + predict_flops(T, R, K), ''))
    cov = model.promp.cov
    print(
        f'conditioning: H cov reads the whole {cov.shape} weight covariance '
        f'({cov.nbytes / 1e6:.2f} MB); reading it once takes '
        f'{timings(lambda: np.add.reduce(cov, axis=None), 50).min() * 1e6:.0f} us here')
    cmean, ccov = model.condition(scene, [vp]).predict(scene, [0.5])
    print(
        f'sanity: conditioned mean {np.linalg.norm(cmean[0] - via_pos) * 1e3:.2f} mm from the '
        'via-point '
        f'(largest posterior std {np.sqrt(np.linalg.eigvalsh(ccov[0]).max()) * 1e3:.2f} mm, via '
        'std '
        f'{VIA_STD * 1e3:.0f} mm)')
    return name, rows


def leave_one_out(demos, full, scene):
    """One line: every leave-one-demo-out fit cold and warm-started from the full fit (init=)."""
    z = np.linspace(0.0, 1.0, 100)
    folds = [demos[:i] + demos[i + 1:] for i in range(len(demos))]
    out = {}
    for how, options in (('cold', {}), ('warm', {'init': full.promp})):
        t0 = time.perf_counter()
        fits = [TPProMP.fit(fold, **options) for fold in folds]
        out[how] = (time.perf_counter() - t0, fits)
    diff = max(
        np.abs(
            np.concatenate([
                a.predict(scene, z)[0] - b.predict(scene, z)[0],
                np.sqrt(np.einsum('tii->ti',
                                  a.predict(scene, z)[1])) -
                np.sqrt(np.einsum('tii->ti',
                                  b.predict(scene, z)[1]))
            ])).max() for a, b in zip(out['cold'][1], out['warm'][1]))
    iters = {how: sorted({f.summary['n_iter'] for f in fits}) for how, (_, fits) in out.items()}
    return (
        f'leave-one-out, {len(folds)} folds: cold {out["cold"][0] * 1e3:.0f} ms (iterations '
        f'{iters["cold"]}), '
        f'warm-started from the full fit {out["warm"][0] * 1e3:.0f} ms (iterations '
        f'{iters["warm"]}); '
        f'largest difference of predicted mean / std, warm - cold: {diff:.1e} m')


def realistic_fits(n, args):
    """
    Realistic recordings, 4 frames, 21 RBFs: a row of our fit against the synthetic n x 23.

    Returns (rows, stopping-check rows (label, n_iter, mean diff, std diff)).
    """
    from tp_promp_ros.core import Demo
    from tp_promp_ros.core.basis import Basis

    config = dataclasses.replace(REALISTIC, samples=(20, 30))
    sets = []
    for seed in range(args.seed, args.seed + 5):
        recordings = realistic_recordings('pick_place', n, seed=seed, config=config)
        sets.append([Demo(r.times, r.states[:, :3], dict(r.frames), r.name) for r in recordings])
    basis = Basis()
    fits = []

    def fit_all():
        fits[:] = [TPProMP.fit(d, basis=basis, frames='all') for d in sets]
    synthetic = shape_demos(n, 23, args.seed)
    t_ours = timings(fit_all, args.fit_repeats) / len(sets)
    t_base = timings(lambda: TPProMP.fit(synthetic, basis=basis), args.fit_repeats)
    samples = sorted({len(d.times) for demos in sets for d in demos})
    iters = [f.summary['n_iter'] for f in fits]
    base_iter = TPProMP.fit(synthetic, basis=basis).summary['n_iter']
    print(f'\n## realistic: {n} demos x {samples[0]} - {samples[-1]} samples (each demo at '
          f'phases of its own), 4 frames, {fits[0].promp.n_weights} stacked weights, '
          f'{len(sets)} seeds; EM iterations {iters} (synthetic {n}x23: {base_iter})')
    p, K = fits[0].promp.n_weights, basis.n_features
    flops = np.mean([fit_flops(n, n, sum(len(d.times) for d in demos), p // K, K, k)[0]
                     for demos, k in zip(sets, iters)])
    rows = [(f'EM fit realistic {n} demos (reference: synthetic {n}x23)', ('fit', 'realistic'),
             t_ours, t_base, flops, f'{np.mean(iters):.1f} / {base_iter}')]
    z = np.linspace(0.0, 1.0, 100)
    stops = []
    for demos, fit in zip(sets, fits):
        scene = dict(demos[0].frames)
        long = TPProMP.fit(demos, basis=basis, frames='all', max_iter=STOP_ITER, tol=0.0)
        (m1, c1), (m2, c2) = fit.predict(scene, z), long.predict(scene, z)
        sd1, sd2 = (np.sqrt(np.einsum('tii->ti', c)) for c in (c1, c2))
        stops.append((f'realistic {n} demos', fit.summary['n_iter'], np.abs(m1 - m2).max(),
                      np.abs(sd1 - sd2).max()))
    return rows, stops


def report(rows, peak):
    """Markdown table of the jobs; returns the list of (PASS?, what) verdicts."""
    print(
        '\n| job | ours median [ms] | ours min [ms] | iterations ours / reference | MFLOP '
        '| x peak (median) | reference median [ms] (mp, or the baseline the row names) '
        '| reference / ours (median) | targets (median) |')
    print('|---|---:|---:|---|---:|---:|---:|---:|---|')
    verdicts = []
    for label, key, ours, theirs, flops, iters in rows:
        om, tm = np.median(ours), np.median(theirs)
        at_peak = om / (flops / peak)
        checks = []
        if key in TARGET_MS:
            checks.append((om * 1e3 <= TARGET_MS[key], f'<= {TARGET_MS[key]:g} ms'))
        if key in TARGET_SPEEDUP:
            checks.append((tm / om >= TARGET_SPEEDUP[key], f'>= {TARGET_SPEEDUP[key]:g}x mp'))
        if key[0] in ('predict', 'condition'):
            checks.append((at_peak <= TARGET_PEAK_RATIO, f'<= {TARGET_PEAK_RATIO:g}x peak'))
        verdicts += [(ok, f'{label}: {what}') for ok, what in checks]
        text = ', '.join(f'{what} {"PASS" if ok else "MISS"}' for ok, what in checks)
        ratio = f'{tm / om:.0f}x' if tm >= 10 * om else f'{tm / om:.2f}x'
        print(
            f'| {label} | {om * 1e3:.3f} | {ours.min() * 1e3:.3f} | {iters} | {flops / 1e6:.2f} | '
            f'{at_peak:.1f} '
            f'| {tm * 1e3:.2f} | {ratio} | {text} |')
    return verdicts


def stopping_check(shape, seed):
    """
    Compare the default stopping rule with STOP_ITER iterations.

    Returns (n_iter, max |mean difference|, max |std difference|) in metres.
    """
    demos = shape_demos(*shape, seed)
    scene = pick_and_place_scene(np.random.default_rng(seed + 1), 'any', N_DISTRACTORS,
                                 DEFAULT_CONFIG)
    z = np.linspace(0.0, 1.0, 100)
    fit, long = TPProMP.fit(demos), TPProMP.fit(demos, max_iter=STOP_ITER, tol=0.0)
    (m1, c1), (m2, c2) = fit.predict(scene, z), long.predict(scene, z)
    sd1, sd2 = (np.sqrt(np.einsum('tii->ti', c)) for c in (c1, c2))
    return fit.summary['n_iter'], np.abs(m1 - m2).max(), np.abs(sd1 - sd2).max()


def main():
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--threads', type=int,
                    help='OPENBLAS_NUM_THREADS (set before numpy is imported)')
    ap.add_argument('--shape', type=parse_shape, action='append',
                    help='N_DEMOSxN_SAMPLES, repeatable (default: 6x23 and 10x100)')
    ap.add_argument('--repeats', type=int, default=200,
                    help='repeats of predict / condition (default 200)')
    ap.add_argument('--fit-repeats', type=int, default=15,
                    help='repeats of our EM fit (default 15)')
    ap.add_argument('--ref-fit-repeats', type=int, default=3,
                    help="repeats of movement_primitives' fit (default 3)")
    ap.add_argument(
        '--stop-shapes', default='6x23,10x100,6x2000',
        help=f'shapes whose default fit is compared with {STOP_ITER} iterations ("" to skip)')
    ap.add_argument('--realistic', type=int, default=6,
                    help='demos of the realistic shape (default 6; 0 skips it)')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--plain-malloc', action='store_true',
                    help="glibc's default malloc thresholds (freed memory handed back)")
    args = ap.parse_args()
    kept = not args.plain_malloc and keep_freed_memory()
    shapes = args.shape or [(6, 23), (10, 100)]
    stop_shapes = [parse_shape(s) for s in args.stop_shapes.split(',') if s.strip()]

    import movement_primitives
    from movement_primitives.promp import ProMP as RefProMP

    t_start = time.perf_counter()
    print('# bench_core: TP-ProMP core vs movement_primitives ProMP and the flop limit')
    print(f'numpy {np.__version__}, scipy {scipy.__version__}, movement_primitives '
          f'{getattr(movement_primitives, "__version__", "?")}, python {sys.version.split()[0]}')
    threads = os.environ.get('OPENBLAS_NUM_THREADS', 'unset (OpenBLAS default: all cores)')
    print(f'OPENBLAS_NUM_THREADS={threads}, cpu_count={os.cpu_count()}, '
          f'loadavg at start={tuple(round(x, 2) for x in os.getloadavg())}; freed memory '
          f'{"kept, as the nodes do" if kept else "handed back (glibc defaults)"}')
    peak_start = peak_flops()
    rows = []
    for shape in shapes:
        rows += bench_shape(shape, args, RefProMP)[1]
    realistic_rows, realistic_stops = realistic_fits(args.realistic, args) if args.realistic \
        else ([], [])
    rows += realistic_rows
    peak_end = peak_flops()
    peak = max(peak_start, peak_end)
    print(
        f'\npeak (best {PROBE_N}x{PROBE_N} matmul): {peak_start / 1e9:.1f} GFLOP/s at the start, '
        f'{peak_end / 1e9:.1f} at the end; using {peak / 1e9:.1f}')
    verdicts = report(rows, peak)

    if stop_shapes or realistic_stops:
        print(
            f'\n| stopping check | iterations (tol 1e-5 m) | max |mean - mean after {STOP_ITER} '
            'it.| [m] '
            f'| max |std - std after {STOP_ITER} it.| [m] | within 1e-5 m |')
        print('|---|---:|---:|---:|---|')
        for shape in stop_shapes:
            n_iter, dm, ds = stopping_check(shape, args.seed)
            ok = max(dm, ds) <= 1e-5
            verdicts.append((ok, f'stopping {shape[0]}x{shape[1]}'))
            print(
                f'| {shape[0]}x{shape[1]} | {n_iter} | {dm:.2e} | {ds:.2e} | '
                f'{"PASS" if ok else "MISS"} |'
            )
        for label, n_iter, dm, ds in realistic_stops:
            ok = max(dm, ds) <= 1e-5
            verdicts.append((ok, f'stopping {label}'))
            print(f'| {label} | {n_iter} | {dm:.2e} | {ds:.2e} | {"PASS" if ok else "MISS"} |')

    print(f'\nloadavg at end={tuple(round(x, 2) for x in os.getloadavg())}')
    missed = [what for ok, what in verdicts if not ok]
    print(
        f'overall: {len(verdicts) - len(missed)}/{len(verdicts)} targets met (judged on medians)' +
        (f'; missed: {"; ".join(missed)}' if missed else '') +
        f'; wall time {time.perf_counter() - t_start:.1f} s')


if __name__ == '__main__':
    main()
