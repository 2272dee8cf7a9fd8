"""Command line: ``tp-promp demo`` (the main job) and room for more subcommands.

``tp-promp demo --out DIR`` loads the embedded sample demos (8 training demos
with both objects on the right half of the table, one held-out scene in the
extrapolation region), trains TP-ProMP, predicts the held-out scene, conditions
the prediction on a via-point and compares it against the held-out ground truth
and a global (single world frame) ProMP.  It prints a table of position errors
in millimetres and writes DIR/tp_promp_demo.png.
"""

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .core.errors import TPProMPError

PROG = 'tp-promp'
FIGURE = 'tp_promp_demo.png'
#: Row labels of the error table, in print order.
ROW_TP, ROW_COND, ROW_GLOBAL = 'TP-ProMP', 'TP-ProMP + via-point', 'global ProMP'


@dataclass
class PredictionErrors:
    """Position errors (m) of a predicted mean against the ground truth at the same phases."""

    start: float
    end: float
    mean: float
    via: float = None   # distance of the mean to the via-point at its phase

    @classmethod
    def of(cls, mean_xyz, truth_xyz, via=None):
        err = np.linalg.norm(mean_xyz - truth_xyz, axis=1)
        return cls(float(err[0]), float(err[-1]), float(err.mean()), via)


def truth_at(truth, phases):
    """Ground-truth positions (T, 3) at ``phases``, linearly interpolated over the truth demo's own phase."""
    return np.column_stack([np.interp(phases, truth.phase, truth.states[:, k]) for k in range(3)])


def run_demo(learner='em', n_phases=100, via_phase=0.5, via_shift=(0.0, 0.03, 0.03), via_std=0.005,
             n_rbf=21):
    """Train on the sample demos, predict and condition the held-out scene; returns a dict of results.

    Keys: train, test, truth, phases, truth_xyz, via (phase, position), tp, cond, glob
    (each (mean, cov)), errors (row label -> :class:`PredictionErrors`), model.
    """
    from .core.basis import Basis
    from .core.demos import ViaPoint, check_phases
    from .core.frames import RigidTransform
    from .core.sample_data import read_sample_demos
    from .core.tppromp import TPProMP

    if n_phases < 2:
        raise TPProMPError(f'need at least 2 phases to predict, got {n_phases}')
    via_phase = float(check_phases([via_phase], 'via-point phase')[0])
    if not (np.isfinite(via_std) and via_std > 0):
        raise TPProMPError(f'via-point std must be a positive distance in metres, got {via_std}')
    train, test, truth = read_sample_demos()
    phases = np.linspace(0.0, 1.0, n_phases)
    truth_xyz = truth_at(truth, phases)

    model = TPProMP.fit(train, basis=Basis(n_rbf=n_rbf), learner=learner)
    tp_mean, tp_cov = model.predict(test.frames, phases)

    via_pos = truth_at(truth, [via_phase])[0] + np.asarray(via_shift, dtype=float)
    cond_model = model.condition(test.frames, [ViaPoint(phase=via_phase, position=via_pos, std=via_std)])
    cond_mean, cond_cov = cond_model.predict(test.frames, phases)
    cond_at_via = cond_model.predict(test.frames, np.array([via_phase]))[0][0, :3]

    global_model = TPProMP.fit_global(train, basis=Basis(n_rbf=n_rbf), learner=learner)
    gl_mean, gl_cov = global_model.predict({'world': RigidTransform()}, phases)

    errors = {
        ROW_TP: PredictionErrors.of(tp_mean[:, :3], truth_xyz),
        ROW_COND: PredictionErrors.of(cond_mean[:, :3], truth_xyz, float(np.linalg.norm(cond_at_via - via_pos))),
        ROW_GLOBAL: PredictionErrors.of(gl_mean[:, :3], truth_xyz),
    }
    return dict(train=train, test=test, truth=truth, phases=phases, truth_xyz=truth_xyz,
                via=(via_phase, via_pos), tp=(tp_mean, tp_cov), cond=(cond_mean, cond_cov),
                glob=(gl_mean, gl_cov), errors=errors, model=model)


def format_table(errors):
    """The error table (mm) as lines: model, start, end, mean over phases, distance to the via-point."""
    lines = [f'{"model":22s} {"start [mm]":>10s} {"end [mm]":>10s} {"mean [mm]":>10s} {"via [mm]":>10s}']
    for label, e in errors.items():
        via = '-' if e.via is None else f'{1e3 * e.via:.1f}'
        lines.append(f'{label:22s} {1e3 * e.start:10.1f} {1e3 * e.end:10.1f} {1e3 * e.mean:10.1f} {via:>10s}')
    return lines


def _xy(pose):
    return f'({pose.b[0]:.2f}, {pose.b[1]:+.2f})'


def cmd_demo(args):
    """`tp-promp demo`: train, predict, condition, print the error table and write the figure."""
    res = run_demo(args.learner, args.phases, args.via_phase, args.via_shift, args.via_std, args.n_rbf)
    test, model = res['test'], res['model']
    print(f'{PROG} demo: TP-ProMP ({args.learner}) on {len(res["train"])} sample demos, frames '
          f'{", ".join(model.frame_names)}, both objects at y < 0 in training')
    print('held-out scene (extrapolation, y > 0): '
          + ', '.join(f'{n} at {_xy(test.frames[n])}' for n in model.frame_names))
    vz, vp = res['via']
    shift_mm = ', '.join(f'{1e3 * s:+.0f}' for s in args.via_shift)
    print(f'via-point at phase {vz:.2f}: ground truth + ({shift_mm}) mm = ({vp[0]:.3f}, {vp[1]:.3f}, {vp[2]:.3f}) m, '
          f'std {1e3 * args.via_std:.0f} mm; errors against the held-out ground truth over {len(res["phases"])} phases:')
    print()
    for line in format_table(res['errors']):
        print(line)
    if not args.no_plot:
        from .plot import plot_demo
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / FIGURE
        preds = [(ROW_GLOBAL, *res['glob'], 'tab:red'), (ROW_TP, *res['tp'], 'tab:blue'),
                 (ROW_COND, *res['cond'], 'tab:orange')]
        plot_demo(path, res['train'], res['truth'], res['phases'], preds, res['via'], test.frames)
        print()
        print(f'figure: {path}')
    return 0


def build_parser():
    """argparse parser with one subparser per command (``demo``; more can be added)."""
    ap = argparse.ArgumentParser(prog=PROG, description='Task-Parameterized ProMPs (TP-ProMP) tools.')
    sub = ap.add_subparsers(dest='command', required=True, metavar='COMMAND')
    demo = sub.add_parser('demo', help='train on the sample demos, predict a held-out scene, plot',
                          description=__doc__.split('\n\n')[1])
    demo.add_argument('--out', type=Path, default=Path('out'), help='directory for the figure (default: out)')
    demo.add_argument('--learner', choices=['em', 'ridge'], default='em', help='weight-distribution learner')
    demo.add_argument('--n-rbf', type=int, default=21, help='Gaussian basis functions per dimension (default 21)')
    demo.add_argument('--phases', type=int, default=100, help='phases to predict (default 100)')
    demo.add_argument('--via-phase', type=float, default=0.5, help='phase of the via-point (default 0.5)')
    demo.add_argument('--via-shift', type=float, nargs=3, default=(0.0, 0.03, 0.03), metavar=('DX', 'DY', 'DZ'),
                      help='via-point offset from the ground truth, metres (default 0 0.03 0.03)')
    demo.add_argument('--via-std', type=float, default=0.005, help='via-point std, metres (default 0.005)')
    demo.add_argument('--no-plot', action='store_true', help='print the table only')
    demo.set_defaults(func=cmd_demo)
    return ap


def main(argv=None):
    """Entry point of ``tp-promp``; returns the exit code (0 ok, 1 on a TP-ProMP or file error)."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (TPProMPError, OSError) as e:
        msg = ' '.join(str(e).split())
        print(f'{PROG}: error: {msg}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
