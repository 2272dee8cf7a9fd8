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

"""`tp-promp evaluate --observe`: the online table against the static prediction (issue 21)."""

import json
import os
import re
import subprocess
import sys

import pytest

from tp_promp_ros.cli import main

ROW = re.compile(r'^\| TP-ProMP \| (\d+) % \| ([\d.]+) \| ([\d.]+) \| ([\d.]+)x \| ([\d.]+) \| '
                 r'([\d.]+) \| ([\d.]+)x \| ([\d.]+) / ([\d.]+) \| - \| 1 \|$')


def test_observe_prints_one_row_per_fraction_and_writes_the_table(tmp_path, capsys):
    # in order and once each, however given
    code = main(['evaluate', '--task', 'shooting', '--observe', '0.3,0.1,0.3', '--repeats', '1',
                 '--n-train', '3', '--methods', 'tp-promp', 'promp', '--no-plot', '--out',
                 str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    rows = [ROW.match(line) for line in out.splitlines() if line.startswith('| TP-ProMP |')]
    assert [int(r.group(1)) for r in rows] == [10, 30]
    for r in rows:
        rest_static, rest_observed, ratio = (float(r.group(k)) for k in (2, 3, 4))
        assert ratio == pytest.approx(rest_observed / rest_static, abs=0.006)
        assert 0 <= float(r.group(8)) <= float(r.group(9)) <= 1
    assert (tmp_path / 'evaluation_online.md').read_text().count('| TP-ProMP |') == 2


@pytest.mark.parametrize('value', ['0', '0.3,1.2', 'half'])
def test_bad_fractions_are_one_line_argument_errors(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as exc:
        main(['evaluate', '--task', 'shooting', '--observe', value, '--out', str(tmp_path)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and 'Traceback' not in err and '--observe' in err


#: Run in a fresh interpreter, as the CLI runs (one thread: evaluate_online forks only there;
#: the test process's worker threads would keep it in one): each fit says its process.
IN_WORKERS = """
import json, os, sys
from dataclasses import replace
from tp_promp_ros import single_blas_thread
from tp_promp_ros.evaluation.online import evaluate_online
from tp_promp_ros.evaluation.protocol import standard_methods, task_splits
method, pids, seen = standard_methods()['tp-promp'], [], []

def fit(train, validation):
    open(os.path.join(sys.argv[1], str(os.getpid())), 'a').close()
    return method.fit(train, validation)
out = []
for workers in (1, 2):
    rows = evaluate_online(task_splits('shooting', 3, 2, seed=4), [replace(method, fit=fit)],
                           (0.3,), workers=workers, progress=lambda *p: seen.append(p))
    out.append([[r.fraction, r.rest.tolist(), r.end.tolist(), r.phase_error.tolist(), r.trust]
                for r in rows])
    pids.append(sorted(int(f) for f in os.listdir(sys.argv[1])))
    for f in os.listdir(sys.argv[1]):
        os.unlink(os.path.join(sys.argv[1], f))
print(json.dumps({'rows': out, 'pids': pids, 'seen': seen, 'me': os.getpid()}))
"""


def test_splits_in_worker_processes_give_the_rows_of_one_process(tmp_path):
    done = subprocess.run([sys.executable, '-c', IN_WORKERS, str(tmp_path)], capture_output=True,
                          text=True, timeout=120, env={**os.environ, 'PYTHONHASHSEED': '0'})
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got['rows'][0] == got['rows'][1]  # to the bit
    assert len(got['rows'][0]) == 1 and len(got['rows'][0][0][1]) == 2
    assert got['pids'][0] == [got['me']] and got['me'] not in got['pids'][1]  # in workers
    assert got['seen'] == [[1, 2], [2, 2]] * 2


#: A worker that dies (killed, out of memory) while the splits run in worker processes.
DYING_WORKER = """
import os
from dataclasses import replace
from tp_promp_ros import single_blas_thread
from tp_promp_ros.evaluation.online import evaluate_online
from tp_promp_ros.evaluation.protocol import EvaluationError, standard_methods, task_splits
me = os.getpid()

def fit(train, validation):
    if os.getpid() != me:
        os._exit(9)
try:
    evaluate_online(task_splits('shooting', 3, 2, seed=4),
                    [replace(standard_methods()['tp-promp'], fit=fit)], (0.3,), workers=2)
except EvaluationError as exc:
    print(exc)
"""


def test_a_worker_that_dies_is_an_evaluation_error_saying_so(tmp_path):
    done = subprocess.run([sys.executable, '-c', DYING_WORKER], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout == ('a worker process died (killed, out of memory?) after 0 of 2 splits; '
                           'fewer workers need less memory\n')


@pytest.mark.parametrize('value', ['0', '-2', 'two'])
def test_bad_workers_are_one_line_argument_errors(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as exc:
        main(['evaluate', '--task', 'shooting', '--observe', '0.3', '--workers', value,
              '--out', str(tmp_path)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and 'Traceback' not in err and '--workers' in err
