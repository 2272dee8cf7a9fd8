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
How auto picks among its candidates: the margin of core/auto.py's rule, on realistic recordings.

    .venv/bin/python bench/bench_selection_rule.py [--seed 2000] [--splits 20]
                                                   [--margins 0 0.25 0.5 0.75 1 1.5]

Per split (bench_learner_defaults.py's splits: 6 training, 5 test
recordings), every candidate of the learner's auto grid gets its
leave-one-demo-out fold errors on the training recordings (fit_auto's table)
and its error on the test recordings as fixed settings.  A rule is a
function of the table alone, so each margin's choice (core.auto.ranked) is
scored by the test error of the candidate it picks, without refitting.
Printed per clock and margin: the mean test error over the splits, as a
ratio to the best fixed configuration (the oracle) and to the old defaults
(crop+dtw / objects / n_rbf 21).

MARGIN was chosen with --seed 2000 (splits 2000 - 2019); it is judged on
splits it was not chosen on: --seed 3000 and bench_learner_defaults.py's
1000 - 1009.
"""

import argparse
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# before numpy loads: OpenBLAS reads its thread count once, when numpy imports it
from tp_promp_ros import single_blas_thread  # noqa: E402,F401,I100
import numpy as np  # noqa: E402,I100
from bench_learner_defaults import (  # noqa: E402,I100,I202
    as_read, learner_config, N_TEST, N_TRAIN, TASKS)

OLD = ('crop+dtw', 'objects', 21)


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seed', type=int, default=2000, help='seed of the first split')
    ap.add_argument('--splits', type=int, default=20, help='splits per task')
    ap.add_argument('--margins', type=float, nargs='+', default=[0, 0.25, 0.5, 0.75, 1, 1.5])
    ap.add_argument('--tasks', nargs='+', choices=TASKS, default=list(TASKS))
    return ap.parse_args(argv)


def split_table(task, seed):
    """Return one split's LOO Scores of every candidate and candidate -> test errors per clock."""
    from tp_promp_ros.core.auto import fit_auto, Score
    from tp_promp_ros.core.tppromp import TPProMP
    from tp_promp_ros.datasets.realistic import realistic_split
    from tp_promp_ros.evaluation.learner_defaults import configurations, fixed_errors

    split = realistic_split(task, seed, N_TRAIN, N_TEST)
    demos = [as_read(r) for r in split.train]
    config = learner_config()
    model = fit_auto(TPProMP, demos, pipelines=configurations(config.pipeline())[0],
                     poly_order=config.poly_order, margin=0.0)[0]
    scores = [Score.from_dict(c) for c in model.summary['auto']['candidates']]
    return scores, fixed_errors(demos, split.test, config.pipeline())


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from tp_promp_ros.core.auto import Candidate, ranked
    from tp_promp_ros.evaluation.learner_defaults import best_fixed, CLOCKS

    tables = {}
    for task in args.tasks:
        tables[task] = []
        for s in range(args.splits):
            tables[task].append(split_table(task, args.seed + s))
            print(f'{task} split {args.seed + s} done', flush=True)
    old = Candidate(*OLD)
    for clock in CLOCKS:
        print()
        print(f'{clock} clock, splits {args.seed} - {args.seed + args.splits - 1}: mean test '
              "error of the rule's choice / best fixed configuration, / old defaults")
        print()
        print('| margin (paired SE) | ' + ' | '.join(args.tasks) + ' | worst / best |')
        print('|---:|' + '---:|' * len(args.tasks) + '---:|')
        for margin in args.margins:
            cells, worst = [], 0.0
            for task in args.tasks:
                rows = tables[task]
                _, best = best_fixed([fixed for _, fixed in rows], clock)
                error = np.mean([fixed[ranked(scores, margin)[0].candidate][clock]
                                 for scores, fixed in rows])
                base = np.mean([fixed[old][clock] for _, fixed in rows])
                cells.append(f'{error / best:.3f} / {error / base:.3f}')
                worst = max(worst, error / best)
            print(f'| {margin:g} | ' + ' | '.join(cells) + f' | {worst:.3f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
