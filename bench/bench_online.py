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
Online prediction benchmark on the realistic recordings (issue 21).

    .venv/bin/python bench/bench_online.py [--splits 30] [--seed 0] [--out out/bench_online]
        [--workers N]

Per task of ``realistic.REALISTIC_TASKS`` and split i (``realistic_split(task, seed + i)``:
6 training recordings at one drawn rate, durations 19 - 39 samples at it, so the demos differ
in speed up to 2x, plus their own time warps), TP-ProMP is fit on the training recordings as
exported (repeated stamps merged), one component (pouring: two, the left and the right pour),
and its observation trust calibrated on them.  The test recording is observed as a live stream
gives it: its true sample times from its start, its noisy tracked states (``--stamps
export``: at its export stamps instead, the training demos' time base; ``--export aligned``:
recordings stamped by a real DTW export onto one reference recording, ``RealisticConfig.export``,
instead of a random warp each).  With 10, 30 and
50 % of it observed, duration unknown, the observed model is scored against the static
prediction (:mod:`tp_promp_ros.evaluation.online`).  Prints the markdown table, writes it
(``online.md``) and, with matplotlib, ``online.png`` (error ratio vs observed fraction).

``--learner``: the models ``learner_node`` trains (its ``train()``, no rclpy) from bags of the
training recordings as exported with its default parameters (``--sample-rate``: and its
``sample_rate`` set to the recorder's rate) (auto, preprocessing, positions only, one
component; ``--modes``: the core rows' components, pouring 2; ``--orientation``: with its
``orientation`` true, 7-D), as it writes them (its default
``calibrate_observation``: the trust calibrated on the demos it fit) and with that trust
removed (what an uncalibrated model does), one training per split for both rows.
"""

import argparse
from dataclasses import replace
from pathlib import Path
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros import single_blas_thread  # noqa: E402,F401,I100
from msg_adapters import default_pose_topic  # noqa: E402,I100
from tp_promp_ros.core.auto import demo_digest  # noqa: E402
from tp_promp_ros.core.demos import Demo  # noqa: E402
from tp_promp_ros.core.observe import TRUST_KEY  # noqa: E402
from tp_promp_ros.core.tppromp import TPProMP  # noqa: E402
from tp_promp_ros.datasets.realistic import EXPORTS  # noqa: E402
from tp_promp_ros.datasets.realistic import REALISTIC  # noqa: E402
from tp_promp_ros.datasets.realistic import realistic_split  # noqa: E402
from tp_promp_ros.datasets.realistic import REALISTIC_TASKS  # noqa: E402
from tp_promp_ros.datasets.realistic import write_recording_bags  # noqa: E402
from tp_promp_ros.evaluation.online import evaluate_online  # noqa: E402
from tp_promp_ros.evaluation.online import format_online_markdown  # noqa: E402
from tp_promp_ros.evaluation.online import OBSERVED_FRACTIONS  # noqa: E402
from tp_promp_ros.evaluation.online import usable_cpus  # noqa: E402
from tp_promp_ros.evaluation.protocol import Method  # noqa: E402
from tp_promp_ros.evaluation.protocol import Split  # noqa: E402

#: Mixture components per task: pouring has two modes.
COMPONENTS = {'pouring': 2}


def live(recording, name):
    """Return a recording as a live stream gives it: true times, noisy states, tracked poses."""
    return Demo(recording.truth.times, recording.states, dict(recording.frames), name)


def exported(recording, name):
    """Return a recording with its export stamps as the training demos have them, and its truth."""
    merged = Demo(recording.times, recording.truth.states, dict(recording.truth.frames), name)
    return recording.demo(), merged


def splits(task, n, seed, stamps='live', export='warp'):
    """
    Return ``n`` :class:`Split` s of realistic recordings of ``task``.

    stamps 'live': the test recording at its true times (a live stream); 'export': at its export
    stamps, the time base of the training demos (the truth too).  export: the recordings'
    ``RealisticConfig.export``.
    """
    config = replace(REALISTIC, export=export)
    out = []
    for i in range(n):
        s = realistic_split(task, seed=seed + i, n_test=2, config=config)
        train = tuple(r.demo() for r in s.train)
        RECORDINGS.update({demo_digest(d): (r, s.rate_hz) for d, r in zip(train, s.train)})
        test, truth = ((live(s.test[0], 'test'), s.test[0].truth) if stamps == 'live'
                       else exported(s.test[0], 'truth'))
        out.append(Split(i, train, live(s.test[1], 'validation'),
                         test, truth))
    return out


#: learner_node's model per training set (the demos' digests), for both of its rows.
TRAINED = {}
#: The recording (and its split's rate) of each training demo, by its digest: the learner
#: reads the recordings' bags as exported, repeated stamps included.
RECORDINGS = {}


def learner_method(task, calibrated, sample_rate=False, n_components=1, orientation=False):
    """
    Return the Method of the model learner_node trains with its defaults (see --learner).

    ``sample_rate``: with its sample_rate set to the recorder's rate; ``n_components``: its
    n_components (``--modes``); ``orientation``: its orientation (``--orientation``).
    """
    from tp_promp_ros.nodes.training import train, TrainingConfig

    def fit(demos, validation):
        key = (n_components, orientation, *(demo_digest(d) for d in demos))
        if key not in TRAINED:
            recordings, rates = zip(*(RECORDINGS[k] for k in key[2:]))
            with tempfile.TemporaryDirectory() as tmp:
                bags = Path(tmp) / 'bags'
                write_recording_bags(recordings, bags)
                topics = {f: default_pose_topic(f) for f in demos[0].frames}
                TRAINED[key] = train(TrainingConfig(
                    str(bags), str(Path(tmp) / 'model.npz'), object_topics=topics,
                    sample_rate=rates[0] if sample_rate else 0.0,
                    n_components=n_components, orientation=orientation)).model
        model = TRAINED[key]
        if calibrated:
            return model
        summary = {k: v for k, v in model.summary.items() if k != TRUST_KEY}
        return model.replaced(summary=summary)

    label = (f'{task} (learner{", sample_rate" if sample_rate else ""}'
             f'{f", {n_components} modes" if n_components > 1 else ""}'
             f'{", orientation" if orientation else ""}'
             f'{"" if calibrated else ", not calibrated"})')
    return Method(label, label, fit)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--splits', type=int, default=30)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--tasks', nargs='+', choices=REALISTIC_TASKS, default=REALISTIC_TASKS)
    ap.add_argument('--out', type=Path, default=ROOT / 'out' / 'bench_online')
    ap.add_argument('--stamps', choices=('live', 'export'), default='live',
                    help="the test recording's time base: true times (live, default) or the "
                    "training demos' export stamps (a check of what the time base costs)")
    ap.add_argument('--export', choices=EXPORTS, default='warp',
                    help='how the export stamped the recordings: a random warp each (default) '
                    "or a DTW alignment onto the training set's reference recording")
    ap.add_argument('--learner', action='store_true',
                    help="learner_node's models, calibrated as it writes them and not (above)")
    ap.add_argument('--modes', action='store_true',
                    help="with --learner: learner_node's n_components as the core rows' (pouring "
                    '2), not its default 1')
    ap.add_argument('--orientation', action='store_true',
                    help="with --learner: learner_node's orientation true (7-D models)")
    ap.add_argument('--sample-rate', action='store_true',
                    help="with --learner: learner_node's sample_rate set to the recorder's rate")
    ap.add_argument('--workers', type=int, default=usable_cpus(),
                    help='processes for the splits (default: the CPUs this one may use); the '
                    'table is the same as in one')
    args = ap.parse_args()
    rows_by_task, lines = {}, []
    for task in args.tasks:
        t0 = time.perf_counter()
        n = COMPONENTS.get(task, 1)
        modes = n if args.modes else 1
        methods = ([learner_method(task, calibrated, args.sample_rate, modes, args.orientation)
                    for calibrated in (True, False)] if args.learner
                   else [Method(task, task, lambda train, val, n=n: TPProMP.fit(
                       train, n_components=n))])
        rows_by_task[task] = evaluate_online(splits(task, args.splits, args.seed, args.stamps,
                                                    args.export),
                                             methods, OBSERVED_FRACTIONS,
                                             calibrate=not args.learner, workers=args.workers)
        print(f'{task}: {time.perf_counter() - t0:.0f} s', file=sys.stderr, flush=True)
    for task, rows in rows_by_task.items():
        table = format_online_markdown(rows)
        lines += table if not lines else table[2:]
    print('\n'.join(lines))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / 'online.md').write_text('\n'.join(lines) + '\n')
    try:
        from tp_promp_ros.evaluation.plot import plot_online_ratios
    except ImportError:
        print('matplotlib is not installed: no plot', file=sys.stderr)
    else:
        plot_online_ratios(args.out / 'online.png', rows_by_task)


if __name__ == '__main__':
    main()
