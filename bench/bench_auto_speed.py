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
fit_auto's time and choices with the learner's defaults on realistic recordings (issue 22).

    .venv/bin/python bench/bench_auto_speed.py [--cases pick_place:1:6 shooting:2:50 ...]
                                               [--workers 1 2] [--train]
                                               [--modes 2] [--orientation]
                                               [--save table.json] [--compare table.json]

A case task:seed:n is n realistic recordings of the task (datasets/realistic.py, seed),
as the learner reads them (positions only), through fit_auto with the learner's
pipelines (none, crop, dtw, crop+dtw), margin and poly order; one BLAS thread, the
validation in one process or, with --workers N, in N worker processes (fit_auto's workers:
where they repay starting them, ``validate``; several values alternate per case, in this
process).  Printed per case and
workers: the wall time, the CPU seconds of this process and of the workers, and the chosen
candidate.  --train: the learner's whole training instead (``nodes.training.train``, its
default parameters, ``training_workers`` as --workers) on the case's recordings written as
bags: reading, preprocessing, fit_auto and the model file.  --save writes the choices and
the fold errors (of each case's last --workers); --compare reads such a file (from another
version of the code, run in the same window) and prints the largest fold-error difference (m)
and whether every choice is the same.  --modes N and --orientation: the learner's
``n_components`` and ``orientation`` (7-D models of the recordings' quaternions too), as for
two pours.
"""

import argparse
import json
from pathlib import Path
import resource
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# before numpy loads: OpenBLAS reads its thread count once, when numpy imports it
from tp_promp_ros import single_blas_thread  # noqa: E402,F401,I100
import numpy as np  # noqa: E402,I100

DEFAULT_CASES = ('pick_place:11:6', 'shooting:1:6', 'pouring:3:6', 'sweeping:4:6',
                 'pick_place:11:50', 'shooting:1:50')


def cpu_seconds():
    """Return the CPU seconds (user + system) of this process and of its ended children."""
    own, children = (resource.getrusage(w)
                     for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


def run_case(case, workers=1, bags=None, n_components=1, orientation=False):
    """
    Return (seconds, the model's summary['auto']) of fit_auto on one case task:seed:n.

    With ``bags`` (a folder): of the learner's train() on the case written there as bags.
    ``n_components``, ``orientation``: the learner's parameters of those names.
    """
    from tp_promp_ros.core.auto import fit_auto, preprocessing_variants
    from tp_promp_ros.core.demos import Demo
    from tp_promp_ros.core.tppromp import TPProMP
    from tp_promp_ros.datasets.realistic import realistic_recordings, write_recording_bags
    from tp_promp_ros.nodes.training import train, TrainingConfig

    task, seed, n = case.split(':')
    recordings = realistic_recordings(task, int(n), seed=int(seed))
    if bags is not None:
        folder = Path(bags) / case.replace(':', '_')
        if not folder.exists():
            write_recording_bags(recordings, folder)
        config = TrainingConfig(str(folder), str(Path(bags) / 'model.npz'),
                                object_topics={o: f'/{o}/pose' for o in recordings[0].frames},
                                training_workers=workers, n_components=n_components,
                                orientation=orientation)
        t0 = time.perf_counter()
        model = train(config).model
        return time.perf_counter() - t0, model.summary['auto']
    demos = [Demo(r.times, r.states if orientation else r.states[:, :3], dict(r.frames), r.name)
             for r in recordings]
    config = TrainingConfig('', '', n_components=n_components)
    t0 = time.perf_counter()
    model, _ = fit_auto(TPProMP, demos, pipelines=preprocessing_variants(config.pipeline()),
                        poly_order=config.poly_order, margin=config.auto_margin,
                        learner=config.learner, n_components=config.n_components or None,
                        workers=workers)
    return time.perf_counter() - t0, model.summary['auto']


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--cases', nargs='+', default=list(DEFAULT_CASES))
    ap.add_argument('--save', type=Path)
    ap.add_argument('--compare', type=Path)
    ap.add_argument('--workers', type=int, nargs='+', default=[1])
    ap.add_argument('--train', action='store_true')
    ap.add_argument('--modes', type=int, default=1)
    ap.add_argument('--orientation', action='store_true')
    args = ap.parse_args(argv)
    table = {}
    with tempfile.TemporaryDirectory(prefix='bench_auto_speed_') as folder:
        bags = folder if args.train else None
        for case in args.cases:
            for workers in args.workers:
                own, children = cpu_seconds()
                seconds, auto = run_case(case, workers, bags, args.modes, args.orientation)
                own_end, children_end = cpu_seconds()
                c = auto['chosen']
                table[case] = {'seconds': seconds, 'chosen': c, 'candidates': [
                    [r['fold_errors_m'], r['failure'], r['dropped_after']]
                    for r in auto['candidates']]}
                print(f'{case:18s} workers {workers}: {seconds:7.2f} s (CPU {own_end - own:.2f} s'
                      f' here, {children_end - children:.2f} s in workers)  chosen'
                      f' {c["preprocessing"]} / {c["frames"]} / {c["n_rbf"]}:'
                      f' {1e3 * c["error_m"]:.3f} mm')
    if args.save:
        args.save.write_text(json.dumps(table))
    if args.compare:
        other = json.loads(args.compare.read_text())
        for case, row in table.items():
            if case not in other:
                continue
            ref = other[case]
            worst = max((float(np.max(np.abs(np.subtract(a[0], b[0])))) if a[0] else 0.0
                         for a, b in zip(row['candidates'], ref['candidates'])
                         if len(a[0]) == len(b[0])), default=0.0)
            keys = ('preprocessing', 'frames', 'n_rbf')
            same = (all(row['chosen'][k] == ref['chosen'][k] for k in keys)
                    and all(len(a[0]) == len(b[0]) and a[1:] == b[1:]
                            for a, b in zip(row['candidates'], ref['candidates'])))
            print(f'{case:18s} {ref["seconds"]:7.2f} s -> {row["seconds"]:7.2f} s; largest fold'
                  f' error difference {worst:.2e} m; same choice and rounds: {same}')


if __name__ == '__main__':
    main()
