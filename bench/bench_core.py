"""Core speed benchmark (issue 2): EM fit, predict, condition + predict, against movement_primitives.

    .venv/bin/python bench/bench_core.py [--threads N] [--repeats R] [--fit-repeats F] [--ref-fit-repeats G]

Job: 10 synthetic pick-and-place demos with 2 distractors (4 frames), exactly
100 samples each (duration fixed at 99/30 s at 30 Hz; the time warp still
varies), 3-D positions, default Basis() (21 RBF + polynomial up to order 3,
K = 25).  Ours: TPProMP.fit (EM), predict at 100 phases for a new scene,
condition on one world via-point (std 1 cm) and predict.  Reference, in the
same process: movement_primitives.promp.ProMP with 25 weights per dimension on
the same demos' stacked 12-D frame-local trajectories -- its EM `imitate`,
mean_trajectory + var_trajectory at 100 steps, condition_position on the
via-point mapped into all 4 frames + mean/var.  (Its predict gives per-dim
variances of the 12 local dims only; ours also maps to the world and fuses
the frames into full 3x3 covariances.)

Each timing is printed as median and min over repeats (min is the robust
figure on a shared machine); PASS/MISS against the issue's targets is judged
on the median.  --threads N sets OPENBLAS_NUM_THREADS before numpy loads.
"""

import os
import sys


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

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros.core import TPProMP, ViaPoint  # noqa: E402
from tp_promp_ros.core.tppromp import frame_trajectories  # noqa: E402
from tp_promp_ros.datasets.synthetic import DEFAULT_CONFIG, pick_and_place, pick_and_place_scene  # noqa: E402

N_DEMOS, N_DISTRACTORS, N_STEPS, N_PHASES, VIA_STD = 10, 2, 100, 100, 0.01
TARGETS_MS = {'fit': 300.0, 'predict': 0.5, 'condition': 1.0}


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


def fmt_ms(ms):
    return f'{ms:.3f}' if ms < 10 else f'{ms:.1f}'


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--threads', type=int, help='OPENBLAS_NUM_THREADS (set before numpy is imported)')
    ap.add_argument('--repeats', type=int, default=200, help='repeats of predict / condition (default 200)')
    ap.add_argument('--fit-repeats', type=int, default=7, help='repeats of our EM fit (default 7)')
    ap.add_argument('--ref-fit-repeats', type=int, default=3, help="repeats of movement_primitives' fit (default 3)")
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args()

    import movement_primitives
    from movement_primitives.promp import ProMP as RefProMP

    t_start = time.perf_counter()
    load0 = os.getloadavg()
    print('# bench_core: TP-ProMP core vs movement_primitives ProMP')
    print(f'numpy {np.__version__}, scipy {scipy.__version__}, movement_primitives '
          f'{getattr(movement_primitives, "__version__", "?")}, python {sys.version.split()[0]}')
    print(f'OPENBLAS_NUM_THREADS={os.environ.get("OPENBLAS_NUM_THREADS", "unset (OpenBLAS default: all cores)")}, '
          f'cpu_count={os.cpu_count()}, loadavg at start={tuple(round(x, 2) for x in load0)}')

    cfg = dataclasses.replace(DEFAULT_CONFIG, duration=((N_STEPS - 1) / DEFAULT_CONFIG.rate_hz,) * 2)
    demos = pick_and_place(N_DEMOS, seed=args.seed, n_distractors=N_DISTRACTORS, config=cfg)
    assert all(d.states.shape == (N_STEPS, 3) for d in demos)
    rng = np.random.default_rng(args.seed + 1)
    scene = pick_and_place_scene(rng, 'any', N_DISTRACTORS, cfg)
    z = np.linspace(0.0, 1.0, N_PHASES)
    print(f'job: {N_DEMOS} demos x {N_STEPS} steps, {2 + N_DISTRACTORS} frames, 3-D, predict at {N_PHASES} phases')

    # -- ours -------------------------------------------------------------------------
    models = []
    t_fit = timings(lambda: models.append(TPProMP.fit(demos)), args.fit_repeats)
    model = models[-1]
    s = model.summary
    K = model.basis.n_features
    print(f'ours: {model.basis}, K={K}, {model.promp.n_weights} stacked weights, '
          f'EM n_iter={s["n_iter"]}, converged={s["converged"]}')
    t_pred = timings(lambda: model.predict(scene, z), args.repeats)
    mean_mid = model.predict(scene, [0.5])[0][0]
    via_pos = mean_mid + np.array([0.02, -0.01, 0.01])
    vp = ViaPoint(0.5, via_pos, std=VIA_STD)
    t_cond = timings(lambda: model.condition(scene, [vp]).predict(scene, z), args.repeats)
    t_cond_only = timings(lambda: model.condition(scene, [vp]), args.repeats)
    cmean, ccov = model.condition(scene, [vp]).predict(scene, [0.5])
    ours_via_err = np.linalg.norm(cmean[0] - via_pos) * 1e3
    ours_via_std = np.sqrt(np.linalg.eigvalsh(ccov[0]).max()) * 1e3

    # -- reference: movement_primitives on the stacked 12-D local trajectories ----------
    names = model.frame_names
    Ys = np.stack([s for _, s in frame_trajectories(demos, names)])                        # (N, T, 12)
    Ts = np.stack([d.phase for d in demos])
    n_dims = Ys.shape[2]
    refs, iters = [], []

    def ref_fit():
        ref = RefProMP(n_dims=n_dims, n_weights_per_dim=K)
        count = [0]
        inner = ref._maximization

        def counted(*a, **kw):
            count[0] += 1
            return inner(*a, **kw)
        ref._maximization = counted
        ref.imitate(Ts.copy(), Ys)          # imitate normalises its time arrays in place
        refs.append(ref)
        iters.append(count[0])
    t_ref_fit = timings(ref_fit, args.ref_fit_repeats, warmup=0)
    ref = refs[-1]
    print(f'reference: movement_primitives ProMP, n_dims={n_dims}, n_weights_per_dim={K} (normalised RBF only), '
          f'EM imitate iterations={iters[-1]}')
    zr = z.copy()
    t_ref_pred = timings(lambda: (ref.mean_trajectory(zr), ref.var_trajectory(zr)), max(args.repeats // 4, 5))
    poses = [scene[n] for n in names]
    y_local = np.concatenate([p.to_local(via_pos) for p in poses])
    y_cov = np.zeros((n_dims, n_dims))
    for r, p in enumerate(poses):
        y_cov[3 * r:3 * r + 3, 3 * r:3 * r + 3] = p.cov_to_local(VIA_STD ** 2 * np.eye(3))

    def ref_cond():
        c = ref.condition_position(y_local, y_cov, t=0.5, t_max=1.0)
        return c.mean_trajectory(zr), c.var_trajectory(zr)
    t_ref_cond = timings(ref_cond, max(args.repeats // 4, 5))
    rc = ref.condition_position(y_local, y_cov, t=0.5, t_max=1.0)
    ref_mid = rc.mean_trajectory(np.array([0.0, 0.5, 1.0]))[1]
    ref_via_err = np.linalg.norm(ref_mid - y_local) / np.sqrt(len(poses)) * 1e3
    ev = np.linalg.eigvalsh(ref.weight_cov)
    ref_rank = int((ev > 1e-6 * ev.max()).sum())      # directions above its 1e-8 noise floor

    # -- report -----------------------------------------------------------------------------
    print()
    print('| job | ours median [ms] | ours min [ms] | mp median [ms] | mp min [ms] | mp/ours median | mp/ours min '
          '| target | target (median) | faster than mp (median) |')
    print('|---|---:|---:|---:|---:|---:|---:|---|---|---|')
    rows = [('EM fit, 10 demos', 'fit', t_fit, t_ref_fit),
            ('predict, 100 phases', 'predict', t_pred, t_ref_pred),
            ('condition (1 via-point) + predict', 'condition', t_cond, t_ref_cond)]
    status = {}
    for label, key, ours, theirs in rows:
        om, on = np.median(ours) * 1e3, ours.min() * 1e3
        tm, tn = np.median(theirs) * 1e3, theirs.min() * 1e3
        status[key] = (om <= TARGETS_MS[key], om < tm)
        print(f'| {label} | {fmt_ms(om)} | {fmt_ms(on)} | {fmt_ms(tm)} | {fmt_ms(tn)} '
              f'| {tm / om:.1f}x | {tn / on:.1f}x '
              f'| <= {TARGETS_MS[key]:g} ms | {"PASS" if status[key][0] else "MISS"} '
              f'| {"PASS" if status[key][1] else "MISS"} |')
    print()
    print(f'repeats: ours fit {len(t_fit)}, mp fit {len(t_ref_fit)}, ours predict/condition {len(t_pred)}, '
          f'mp predict/condition {len(t_ref_pred)}')
    print(f'breakdown: ours condition alone median {np.median(t_cond_only) * 1e3:.3f} ms, '
          f'min {t_cond_only.min() * 1e3:.3f} ms (the rest of condition + predict is the predict on the new model)')
    print(f'sanity: ours conditioned mean at the via-point is {ours_via_err:.2f} mm off (largest posterior std '
          f'{ours_via_std:.2f} mm, via std {VIA_STD * 1e3:.0f} mm); mp conditioned mean {ref_via_err:.2f} mm off '
          f'(rms over the 4 local frames; its EM has no prior: weight cov rank {ref_rank} of {ref.n_weights} '
          f'above 1e-6 of its largest eigenvalue, fewer than the {n_dims} constrained dims)')
    print(f'loadavg at end={tuple(round(x, 2) for x in os.getloadavg())}')
    n_ok = sum(a and b for a, b in status.values())
    print(f'overall: {"PASS" if n_ok == len(status) else "MISS"} ({n_ok}/{len(status)} jobs within target and '
          f'faster than mp, judged on medians); wall time {time.perf_counter() - t_start:.1f} s')


if __name__ == '__main__':
    main()
