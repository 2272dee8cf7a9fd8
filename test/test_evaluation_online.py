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

import re

import numpy as np
import pytest

from tp_promp_ros.cli import main

ROW = re.compile(r'^\| TP-ProMP \| (\d+) % \| ([\d.]+) \| ([\d.]+) \| ([\d.]+)x \| ([\d.]+) \| '
                 r'([\d.]+) \| ([\d.]+)x \| ([\d.]+) / ([\d.]+) \| - \| 1 \|$')


def test_observe_prints_one_row_per_fraction_and_writes_the_table(tmp_path, capsys):
    code = main(['evaluate', '--task', 'shooting', '--observe', '0.1,0.3', '--repeats', '1',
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


def test_splits_in_worker_processes_give_the_rows_of_one_process(tmp_path):
    from dataclasses import replace
    import os
    from tp_promp_ros.evaluation.online import evaluate_online
    from tp_promp_ros.evaluation.protocol import standard_methods, task_splits
    splits = task_splits('shooting', 3, 3, seed=4)
    method = standard_methods()['tp-promp']

    def fit(train, validation):  # says which process fit it
        (tmp_path / f'{os.getpid()}.{len(list(tmp_path.iterdir()))}').touch()
        return method.fit(train, validation)
    seen, pids = [], []
    rows = []
    for workers in (1, 2):
        rows.append(evaluate_online(splits, [replace(method, fit=fit)], (0.2, 0.4),
                                    workers=workers,
                                    progress=lambda done, total: seen.append((done, total))))
        pids.append({int(f.name.split('.')[0]) for f in tmp_path.iterdir()})
        for f in tmp_path.iterdir():
            f.unlink()
    assert seen == [(1, 3), (2, 3), (3, 3)] * 2
    assert pids[0] == {os.getpid()} and os.getpid() not in pids[1]  # in workers, there
    for one, two in zip(*rows):
        assert (one.label, one.fraction, one.trust) == (two.label, two.fraction, two.trust)
        for a, b in ((one.rest, two.rest), (one.end, two.end), (one.phase_error, two.phase_error)):
            assert a.shape == (3, 2) or a.shape == (3,)
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize('value', ['0', '-2', 'two'])
def test_bad_workers_are_one_line_argument_errors(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as exc:
        main(['evaluate', '--task', 'shooting', '--observe', '0.3', '--workers', value,
              '--out', str(tmp_path)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and 'Traceback' not in err and '--workers' in err
