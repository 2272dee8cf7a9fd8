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
