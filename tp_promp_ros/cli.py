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
Command line: ``tp-promp demo`` (the main job) and ``tp-promp evaluate`` (the paper's comparison).

``tp-promp demo --out DIR`` loads the embedded sample demos (8 training demos
with both objects on the right half of the table, one held-out scene in the
extrapolation region), trains TP-ProMP, predicts the held-out scene, conditions
the prediction on a via-point and compares it against the held-out ground truth
and a global (single world frame) ProMP conditioned on start and end points
offset from the objects.  It prints a table of position errors
in millimetres and writes DIR/tp_promp_demo.png.

``tp-promp evaluate (--bags DIR | --task TASK) --out DIR`` compares TP-ProMP,
TP-ProMP with its frame set and basis size chosen by leave-one-demo-out error
on the training demos (auto) and its mixture variant with the baselines (a
global ProMP conditioned on start and end points, a time-based TP-GMM, a DMP) over repeated random
splits of N training, one validation and one test demo, and prints the error
table (markdown or CSV): mean +/- SD over the splits of the position error
(mm) of the predicted mean at the start, middle and end and averaged over the
trajectory (and the quaternion distance for 7-D states), and the mean fit and
predict times.  The mixture is scored twice: by the mode closest to the truth
(the paper's rule) and by its most probable mode.  It writes
DIR/evaluation.md, DIR/evaluation.csv and two figures: the first split's
predictions in 3-D (evaluation_predictions.png) and the errors per method
(evaluation_errors.png).
"""

# before numpy loads
from . import single_blas_thread  # noqa: F401

import argparse  # noqa: I100
from dataclasses import dataclass
import importlib.util
import os
from pathlib import Path
import sys

import numpy as np

from .core.demos import states_at
from .core.errors import TPProMPError

PROG = 'tp-promp'
FIGURE = 'tp_promp_demo.png'
EVAL_MARKDOWN, EVAL_CSV = 'evaluation.md', 'evaluation.csv'
EVAL_PREDICTIONS, EVAL_ERRORS = 'evaluation_predictions.png', 'evaluation_errors.png'
EVAL_ONLINE, EVAL_ONLINE_PLOT = 'evaluation_online.md', 'evaluation_online.png'
DEFAULT_OBJECT_TOPICS = (('object_a', '/object_a/pose'), ('object_b', '/object_b/pose'))
#: The bag options of `evaluate` and their defaults (None: DEFAULT_OBJECT_TOPICS).
BAG_DEFAULTS = {'gripper_topic': '/gripper/pose', 'object_topic': None, 'motion_threshold': 0.01,
                'orientation': False, 'sample_rate': 0.0}
#: Row labels of the error table, in print order.
ROW_TP, ROW_COND, ROW_GLOBAL = 'TP-ProMP', 'TP-ProMP + via-point', 'global ProMP + start/end'
#: Modules the package does not install by default:
#: module -> (distribution, pip extra of this package, what needs it, how to do without).
OPTIONAL = {
    'matplotlib': ('matplotlib', 'plot', 'the figures', 'pass --no-plot'),
    'sklearn': ('scikit-learn', 'evaluation', 'the tp-gmm baseline',
                'leave tp-gmm out of --methods'),
}


class MissingDependency(RuntimeError):
    """An optional module a command needs is not installed; the message says how to get it."""


def require(module):
    """Fail before any work when the optional ``module`` (a key of OPTIONAL) is not installed."""
    if importlib.util.find_spec(module) is None:
        dist, extra, needed_for, without = OPTIONAL[module]
        raise MissingDependency(f'{dist} is not installed (needed for {needed_for}): pip install '
                                f"{dist}, or pip install 'tp_promp_ros[{extra}]'; or {without}")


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


def run_demo(learner='em', n_phases=100, via_phase=0.5, via_shift=(0.0, 0.03, 0.03), via_std=0.005,
             n_rbf=21):
    """
    Train on the sample demos, predict and condition the held-out scene; returns a dict of results.

    Keys: train, test, truth, phases, truth_xyz, via (phase, position), tp, cond, glob
    (each (mean, cov)), errors (row label -> :class:`PredictionErrors`), model.
    """
    from .core.basis import Basis
    from .core.demos import check_phases
    from .core.demos import ViaPoint
    from .core.tppromp import TPProMP
    from .datasets.sample_data import read_sample_demos
    from .evaluation.baselines import ConditionedGlobalProMP

    if n_phases < 2:
        raise TPProMPError(f'need at least 2 phases to predict, got {n_phases}')
    via_phase = float(check_phases([via_phase], 'via-point phase')[0])
    if not (np.isfinite(via_std) and via_std > 0):
        raise TPProMPError(f'via-point std must be a positive distance in metres, got {via_std}')
    train, test, truth = read_sample_demos()
    phases = np.linspace(0.0, 1.0, n_phases)
    truth_xyz = states_at(truth, phases)[:, :3]

    model = TPProMP.fit(train, basis=Basis(n_rbf=n_rbf), learner=learner)
    tp_mean, tp_cov = model.predict(test.frames, phases)

    via_pos = states_at(truth, [via_phase])[0, :3] + np.asarray(via_shift, dtype=float)
    cond_model = model.condition(test.frames,
                                 [ViaPoint(phase=via_phase, position=via_pos, std=via_std)])
    cond_mean, cond_cov = cond_model.predict(test.frames, phases)
    cond_at_via = cond_model.predict(test.frames, np.array([via_phase]))[0][0, :3]

    global_model = ConditionedGlobalProMP.fit(train, basis=Basis(n_rbf=n_rbf), learner=learner)
    gl_mean, gl_cov = global_model.predict(truth.frames, phases)

    errors = {
        ROW_TP: PredictionErrors.of(tp_mean[:, :3], truth_xyz),
        ROW_COND: PredictionErrors.of(cond_mean[:, :3], truth_xyz,
                                      float(np.linalg.norm(cond_at_via - via_pos))),
        ROW_GLOBAL: PredictionErrors.of(gl_mean[:, :3], truth_xyz),
    }
    return dict(train=train, test=test, truth=truth, phases=phases, truth_xyz=truth_xyz,
                via=(via_phase, via_pos), tp=(tp_mean, tp_cov), cond=(cond_mean, cond_cov),
                glob=(gl_mean, gl_cov), errors=errors, model=model)


def format_table(errors):
    """
    Return the error table (mm) as lines.

    Model, start, end, mean over phases, distance to the via-point.
    """
    lines = [
        f'{"model":26s} {"start [mm]":>10s} {"end [mm]":>10s} {"mean [mm]":>10s} {"via [mm]":>10s}'
    ]
    for label, e in errors.items():
        via = '-' if e.via is None else f'{1e3 * e.via:.1f}'
        lines.append(
            f'{label:26s} {1e3 * e.start:10.1f} {1e3 * e.end:10.1f} {1e3 * e.mean:10.1f} '
            f'{via:>10s}'
        )
    return lines


def _xy(pose):
    return f'({pose.b[0]:.2f}, {pose.b[1]:+.2f})'


def cmd_demo(args):
    """`tp-promp demo`: train, predict, condition, print the error table and write the figure."""
    if not args.no_plot:
        require('matplotlib')
        writable_out(args.out, [FIGURE])
    res = run_demo(args.learner, args.phases, args.via_phase, args.via_shift, args.via_std,
                   args.n_rbf)
    test, model = res['test'], res['model']
    print(f'{PROG} demo: TP-ProMP ({args.learner}) on {len(res["train"])} sample demos, frames '
          f'{", ".join(model.frame_names)}, both objects at y < 0 in training')
    print('held-out scene (extrapolation, y > 0): '
          + ', '.join(f'{n} at {_xy(test.frames[n])}' for n in model.frame_names))
    vz, vp = res['via']
    shift_mm = ', '.join(f'{1e3 * s:+.0f}' for s in args.via_shift)
    print(
        f'via-point at phase {vz:.2f}: ground truth + ({shift_mm}) mm = ({vp[0]:.3f}, '
        f'{vp[1]:.3f}, {vp[2]:.3f}) m, '
        f'std {1e3 * args.via_std:.0f} mm; errors against the held-out ground truth over '
        f'{len(res["phases"])} phases:'
    )
    print()
    for line in format_table(res['errors']):
        print(line)
    if not args.no_plot:
        from .evaluation.plot import plot_demo
        path = args.out / FIGURE
        preds = [(ROW_GLOBAL, *res['glob'], 'tab:red'), (ROW_TP, *res['tp'], 'tab:blue'),
                 (ROW_COND, *res['cond'], 'tab:orange')]
        plot_demo(path, res['train'], res['truth'], res['phases'], preds, res['via'], test.frames)
        print()
        print(f'figure: {path}')
    return 0


def _int_in(low, high):
    """
    Return an argparse type: an integer in [low, high].

    The bounds keep arrays and seeds within what the tools can use.
    """
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f'expected an integer in [{low}, {high}], got {value}')
        return value
    parse.__name__ = 'integer'
    return parse


#: Upper bounds of the size arguments: beyond them the matrices no longer fit in memory
#: (the weight covariance grows with the square of the basis functions).
MAX_RBF, MAX_PHASES = 200, 100_000
#: Most mixture components of --n-modes: each needs 2 training demos at least.
MAX_MODES = 50
SEED = _int_in(0, 2 ** 63 - 1)


def _object_topic(text):
    """Parse --object-topic (an argparse type): 'FRAME=TOPIC' -> (frame, topic)."""
    frame, sep, topic = text.partition('=')
    if not (sep and frame and topic):
        raise argparse.ArgumentTypeError(
            f'expected FRAME=TOPIC, e.g. object_a=/object_a/pose, got {text!r}')
    return frame, topic


def _learner_number(name, unit):
    """Return the parser of an option checked as learner_node's parameter ``name`` is."""
    def parse(text):
        from .nodes.parameters import LEARNER

        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'expected a number of {unit}, got {text!r}') from None
        reason = LEARNER[name].reason('--' + name.replace('_', '-'), value)
        if reason:
            raise argparse.ArgumentTypeError(reason)
        return value
    return parse


def load_bag_demos(bag_dir, gripper_topic, object_topics, motion_threshold=0.01,
                   orientation=False, sample_rate=0.0):
    """
    One demo per bag under ``bag_dir`` (msg_adapters.bags).

    Any unreadable bag raises its BagError.
    """
    from msg_adapters.bags import find_bags
    from msg_adapters.bags import read_demo_bag

    return [read_demo_bag(bag, gripper_topic, object_topics, motion_threshold, orientation,
                          sample_rate)
            for bag in find_bags(bag_dir)]


def _progress(done, total):
    if done == total or done % max(1, total // 10) == 0:
        print(f'{PROG} evaluate: {done}/{total} splits', file=sys.stderr, flush=True)


def writable_out(out, names):
    """
    Make the --out directory; TPProMPError unless it and the files ``names`` in it can be written.

    Checked before the work, not after it: a run of minutes is not lost to a folder that
    cannot hold its results.
    """
    if out.exists() and not out.is_dir():
        raise TPProMPError(f'--out {out}: exists and is not a directory')
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TPProMPError(f'--out {out}: cannot make the directory ({exc.strerror})') from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise TPProMPError(f'--out {out}: the directory is not writable')
    for name in names:
        target = out / name
        if target.is_dir() or (target.exists() and not os.access(target, os.W_OK)):
            raise TPProMPError(f'--out {out}: {name} exists and cannot be replaced (a '
                               'directory, or not writable)')


def checked_arguments(args):
    """Refuse `evaluate` arguments that would be ignored or fail only after the work."""
    from .evaluation.protocol import check_n_phases

    try:
        check_n_phases(args.phases)
    except TPProMPError:
        raise TPProMPError(f'--phases must be odd, so phase 0.5 is one, got {args.phases}'
                           ) from None
    if args.observe is not None and args.format != 'markdown':
        raise TPProMPError("--format csv is the comparison's; --observe writes markdown")
    if args.task is not None:
        given = [f'--{name.replace("_", "-")}' for name, default in BAG_DEFAULTS.items()
                 if getattr(args, name) != default]
        if given:
            raise TPProMPError(f'{", ".join(given)}: options of --bags, not of --task')
    frames = [frame for frame, _ in args.object_topic or []]
    twice = sorted({f for f in frames if frames.count(f) > 1})
    if twice:
        raise TPProMPError(f'--object-topic: frame(s) {", ".join(twice)} given more than once')


def cmd_evaluate(args):
    """
    `tp-promp evaluate`.

    The repeated-split comparison; prints the table, writes tables and figures.
    """
    from .core.basis import Basis
    from .evaluation.baselines.common import Endpoints
    from .evaluation.protocol import evaluate
    from .evaluation.protocol import format_csv
    from .evaluation.protocol import format_markdown
    from .evaluation.protocol import N_TRAIN
    from .evaluation.protocol import pool_splits
    from .evaluation.protocol import standard_methods
    from .evaluation.protocol import task_splits

    if 'tp-gmm' in args.methods:
        require('sklearn')
    if not args.no_plot:
        require('matplotlib')
    checked_arguments(args)
    if args.observe is not None:
        writable_out(args.out, [EVAL_ONLINE] + ([] if args.no_plot else [EVAL_ONLINE_PLOT]))
    else:
        writable_out(args.out, [EVAL_MARKDOWN, EVAL_CSV] + (
            [] if args.no_plot else [EVAL_PREDICTIONS, EVAL_ERRORS]))
    if args.bags is not None:
        topics = dict(args.object_topic or DEFAULT_OBJECT_TOPICS)
        demos = load_bag_demos(args.bags, args.gripper_topic, topics, args.motion_threshold,
                               args.orientation, args.sample_rate)
        n_train = N_TRAIN if args.n_train is None else args.n_train
        splits = pool_splits(demos, n_train, args.repeats, args.seed)
        source = f'{len(demos)} demos from {args.bags}'
        truth = 'the recorded test demo'
    else:
        splits = task_splits(args.task, args.n_train, args.repeats, args.seed)
        n_train = len(splits[0].train)
        source = f'synthetic task {args.task}'
        truth = "the test demo's noise-free truth"
    frames = list(splits[0].train[0].frames)
    for option, frame in (('--start-frame', args.start_frame), ('--end-frame', args.end_frame)):
        if frame is not None and frame not in frames:
            raise TPProMPError(f'{option} {frame!r} is not a frame of the demos; they have '
                               f'{frames}')
    endpoints = Endpoints(args.start_frame, args.end_frame, args.start_offset, args.end_offset)
    methods = standard_methods(Basis(n_rbf=args.n_rbf), args.learner, endpoints, args.via_std,
                               paired_frames=args.paired_frames, n_modes=args.n_modes,
                               frames=args.frames)
    if args.observe is not None:
        return evaluate_observed(args, splits, methods, source, n_train)
    evaluation = evaluate(splits, [methods[k] for k in dict.fromkeys(args.methods)], args.phases,
                          _progress)
    print(
        f'{PROG} evaluate: {source}; {args.repeats} random splits (seed {args.seed}) of {n_train} '
        'training, '
        f'1 validation and 1 test demo; error of the predicted mean against {truth} at '
        f'{args.phases} phases, '
        f'mean +/- SD over the splits' +
        ('; q = quaternion distance min(|q1 - q2|, |q1 + q2|)' if evaluation.dim == 7 else ''))
    print()
    markdown, table_csv = format_markdown(evaluation), format_csv(evaluation)
    print('\n'.join(markdown) if args.format == 'markdown' else table_csv.rstrip('\n'))
    (args.out / EVAL_MARKDOWN).write_text('\n'.join(markdown) + '\n')
    (args.out / EVAL_CSV).write_text(table_csv)
    written = [args.out / EVAL_MARKDOWN, args.out / EVAL_CSV]
    if not args.no_plot:
        import numpy as np

        from .evaluation.plot import plot_evaluation_errors
        from .evaluation.plot import plot_evaluation_predictions

        phases = np.linspace(0.0, 1.0, evaluation.n_phases)
        written.append(
            plot_evaluation_predictions(args.out / EVAL_PREDICTIONS, evaluation.example_split,
                                        evaluation.example_predictions, phases))
        written.append(plot_evaluation_errors(args.out / EVAL_ERRORS, evaluation))
    print()
    print('written: ' + ', '.join(str(p) for p in written))
    return 0


def evaluate_observed(args, splits, methods, source, n_train):
    """
    `tp-promp evaluate --observe F1,F2,...`: online prediction against the static one.

    The TP-ProMP methods of ``--methods`` only; prints the table, writes DIR/evaluation_online.md
    and, unless --no-plot, DIR/evaluation_online.png.
    """
    from .evaluation.online import by_label
    from .evaluation.online import evaluate_online
    from .evaluation.online import format_online_markdown
    from .evaluation.online import percent
    from .evaluation.online import usable_cpus

    chosen = [methods[k] for k in dict.fromkeys(args.methods) if k.startswith('tp-promp')]
    if not chosen:
        raise TPProMPError('--observe evaluates the TP-ProMP methods: give one of them in '
                           '--methods (tp-promp, tp-promp-auto, tp-promp-gmm)')
    rows = evaluate_online(splits, chosen, args.observe, args.phases, _progress,
                           workers=args.workers or usable_cpus())
    observed = ', '.join(percent(f) for f in args.observe)
    print(f'{PROG} evaluate --observe: {source}; {args.repeats} random splits (seed {args.seed}) '
          f'of {n_train} training demos and 1 test demo, its first {observed} observed, '
          f'duration unknown; errors of the predicted mean at {args.phases} phases, means over '
          'the splits')
    print()
    markdown = format_online_markdown(rows)
    print('\n'.join(markdown))
    written = [args.out / EVAL_ONLINE]
    written[0].write_text('\n'.join(markdown) + '\n')
    if not args.no_plot:
        from .evaluation.plot import plot_online_ratios

        written.append(plot_online_ratios(args.out / EVAL_ONLINE_PLOT, by_label(rows)))
    print()
    print('written: ' + ', '.join(str(p) for p in written))
    return 0


def _workers(text):
    """Parse --workers: a whole number of processes, 1 or more."""
    try:
        workers = int(text)
    except ValueError:
        workers = 0
    if workers < 1:
        raise argparse.ArgumentTypeError(f'--workers must be a whole number >= 1, got {text!r}')
    return workers


def _fractions(text):
    """Parse --observe: comma-separated fractions in (0, 1), returned sorted and distinct."""
    try:
        fractions = [float(f) for f in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected fractions such as 0.1,0.3,0.5, got {text!r}')
    if not fractions or not all(0.0 < f < 1.0 for f in fractions):
        raise argparse.ArgumentTypeError(f'observed fractions must lie in (0, 1), got {text!r}')
    return sorted(set(fractions))  # the table's rows and the plot's points in order, once each


def build_parser():
    """Build the argparse parser with one subparser per command (``demo``, ``evaluate``)."""
    ap = argparse.ArgumentParser(prog=PROG,
                                 description='Task-Parameterized ProMPs (TP-ProMP) tools.')
    sub = ap.add_subparsers(dest='command', required=True, metavar='COMMAND')
    demo = sub.add_parser('demo', help='train on the sample demos, predict a held-out scene, plot',
                          description=__doc__.split('\n\n')[1])
    demo.add_argument('--out', type=Path, default=Path('out'),
                      help='directory for the figure (default: out)')
    demo.add_argument('--learner', choices=['em', 'ridge'], default='em',
                      help='weight-distribution learner')
    demo.add_argument('--n-rbf', type=_int_in(0, MAX_RBF), default=21,
                      help='Gaussian basis functions per dimension (default 21)')
    demo.add_argument('--phases', type=_int_in(2, MAX_PHASES), default=100,
                      help='phases to predict (default 100)')
    demo.add_argument('--via-phase', type=float, default=0.5,
                      help='phase of the via-point (default 0.5)')
    demo.add_argument('--via-shift', type=float, nargs=3, default=(0.0, 0.03, 0.03),
                      metavar=('DX', 'DY', 'DZ'),
                      help='via-point offset from the ground truth, metres (default 0 0.03 0.03)')
    demo.add_argument('--via-std', type=float, default=0.005,
                      help='via-point std, metres (default 0.005)')
    demo.add_argument('--no-plot', action='store_true', help='print the table only')
    demo.set_defaults(func=cmd_demo)

    from .core.frame_sets import FRAME_SETS
    from .evaluation.baselines.global_promp import VIA_STD
    from .evaluation.protocol import N_PHASES
    from .evaluation.protocol import N_REPEATS
    from .evaluation.protocol import N_TRAIN
    from .evaluation.protocol import standard_methods
    from .evaluation.protocol import TASKS

    methods = list(standard_methods())
    ev = sub.add_parser('evaluate',
                        help='compare TP-ProMP with the baselines over repeated random splits',
                        description=__doc__.split('\n\n')[2])
    source = ev.add_mutually_exclusive_group(required=True)
    source.add_argument('--bags', type=Path, metavar='DIR',
                        help='a directory of demo bags, one demo per bag')
    source.add_argument('--task', choices=TASKS,
                        help='a synthetic task (pick_place: the extrapolation split)')
    ev.add_argument(
        '--methods', nargs='+', choices=methods, default=methods, metavar='METHOD',
        help=f'methods to compare, in table order (default: all of {" ".join(methods)})')
    ev.add_argument('--repeats', type=int, default=N_REPEATS,
                    help=f'random splits (default {N_REPEATS})')
    ev.add_argument('--seed', type=SEED, default=0, help='seed of the splits (default 0)')
    ev.add_argument(
        '--n-train', type=int, help=f'training demos per split (default {N_TRAIN} for bags and '
        'pick_place, the task default otherwise)')
    ev.add_argument(
        '--phases', type=_int_in(3, MAX_PHASES + 1), default=N_PHASES,
        help=f'phases the errors are measured at, odd so 0.5 is one (default {N_PHASES})')
    ev.add_argument('--out', type=Path, default=Path('out'),
                    help='directory for tables and figures (default: out)')
    ev.add_argument('--format', choices=['markdown', 'csv'], default='markdown',
                    help='table printed (default markdown)')
    ev.add_argument('--no-plot', action='store_true', help='write the tables only')
    ev.add_argument('--learner', choices=['em', 'ridge'], default='em',
                    help='ProMP weight learner (default em)')
    ev.add_argument('--n-rbf', type=_int_in(0, MAX_RBF), default=21,
                    help='ProMP Gaussian basis functions (default 21)')
    ev.add_argument(
        '--frames', choices=FRAME_SETS,
        help="TP-ProMP's frame set: each object's own frame (objects, the default), per object "
        'its own or a pair frame such as puck -> net (selected), or both kinds (all)')
    ev.add_argument('--paired-frames', action='store_true', help='the same as --frames selected')
    ev.add_argument('--n-modes', type=_int_in(1, MAX_MODES), default=2,
                    help='mixture components of tp-promp-gmm (default 2)')
    ev.add_argument('--start-frame',
                    help='object the frame-less baselines start from (default: the first frame)')
    ev.add_argument('--end-frame',
                    help='object the frame-less baselines end at (default: the last frame)')
    ev.add_argument(
        '--start-offset', type=float, nargs=3, metavar=('DX', 'DY', 'DZ'),
        help='start offset from the start object, metres, world axes '
        '(default: the mean training one)')
    ev.add_argument(
        '--end-offset', type=float, nargs=3, metavar=('DX', 'DY', 'DZ'),
        help='end offset from the end object, metres, world axes (default: the mean training one)')
    ev.add_argument(
        '--via-std', type=float, default=VIA_STD,
        help=f"std of the global ProMP's start/end via-points, metres (default {VIA_STD})")
    ev.add_argument(
        '--observe', type=_fractions, metavar='F1,F2,...',
        help='online prediction instead of the comparison: observe the first F1, F2, ... of each '
        'test motion (duration unknown) and compare the rest-of-motion, end and phase errors '
        'with the static prediction, for the TP-ProMP methods of --methods (e.g. 0.1,0.3,0.5)')
    ev.add_argument(
        '--workers', type=_workers, default=None, metavar='N',
        help='processes for the splits of --observe, each independent, so the table is the '
        "same (default: the CPUs this process may use); the comparison's fit and predict "
        'times are measured in one')
    bags = ev.add_argument_group('bags (with --bags)')
    bags.add_argument('--gripper-topic', default=BAG_DEFAULTS['gripper_topic'],
                      help='gripper PoseStamped or TransformStamped topic')
    bags.add_argument('--object-topic', type=_object_topic, action='append', metavar='FRAME=TOPIC',
                      help='task frame and its PoseStamped topic, repeatable, in frame order '
                           '(default object_a=/object_a/pose object_b=/object_b/pose)')
    bags.add_argument('--motion-threshold', type=_learner_number('motion_threshold', 'metres'),
                      default=BAG_DEFAULTS['motion_threshold'],
                      help='metres the gripper moves before the motion starts (default 0.01)')
    bags.add_argument('--orientation', action='store_true',
                      help='7-D position + quaternion states')
    bags.add_argument('--sample-rate', type=_learner_number('sample_rate', 'Hz'),
                      default=BAG_DEFAULTS['sample_rate'],
                      metavar='HZ',
                      help="the gripper tracker's rate, for recordings whose stamps are not "
                           'their sample times: message i at i / HZ s (default 0: the header '
                           'stamps, repeated ones merged; learner_node sample_rate)')
    ev.set_defaults(func=cmd_evaluate)
    return ap


def main(argv=None):
    """
    Entry point of ``tp-promp``.

    The exit code (0 ok, 1 on a TP-ProMP or file error or a missing optional dependency, 130
    when interrupted).
    """
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (TPProMPError, OSError, MissingDependency) as e:
        msg = ' '.join(str(e).split())
        print(f'{PROG}: error: {msg}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C: no traceback; nothing written is half done
        print(f'{PROG}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
