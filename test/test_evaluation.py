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
The evaluation protocol.

Splits never leak the test demo, scoring rules, tables, seeds, and `tp-promp evaluate`.
"""

import csv
from dataclasses import dataclass
from dataclasses import replace
import io
from pathlib import Path
import re
import struct
import subprocess
import sys

import numpy as np
import pytest
from tp_promp_ros.core import Demo
from tp_promp_ros.core import RigidTransform
from tp_promp_ros.datasets.synthetic import pick_and_place
from tp_promp_ros.evaluation.baselines import states_at
from tp_promp_ros.evaluation.protocol import evaluate
from tp_promp_ros.evaluation.protocol import EvaluationError
from tp_promp_ros.evaluation.protocol import format_csv
from tp_promp_ros.evaluation.protocol import format_markdown
from tp_promp_ros.evaluation.protocol import Method
from tp_promp_ros.evaluation.protocol import pool_splits
from tp_promp_ros.evaluation.protocol import RULE_CLOSEST
from tp_promp_ros.evaluation.protocol import RULE_TOP
from tp_promp_ros.evaluation.protocol import Split
from tp_promp_ros.evaluation.protocol import standard_methods
from tp_promp_ros.evaluation.protocol import task_splits
from tp_promp_ros.evaluation.protocol import trajectory_errors

ROOT = Path(__file__).resolve().parent.parent
SAMPLE_BAGS = ROOT / 'tp_promp_ros' / 'data' / 'sample_bags' / 'demos'
ROW = re.compile(r'^\| (.+?) \| (.+) \|$')


def _fast_methods(*keys):
    return [standard_methods(gmm_candidates=(2, 3))[k] for k in keys]


def _table(stdout):
    """
    Parse a printed markdown table into {label: [mean of each column]}.

    Error columns, then fit and predict ms.
    """
    rows = {}
    for line in stdout.splitlines():
        m = ROW.match(line.strip())
        if m and not m.group(1).startswith(('method', '---')):
            cells = [c.strip() for c in m.group(2).split('|')]
            rows[m.group(1)] = [float(c.split(' +/- ')[0]) for c in cells]
    return rows


# -- splits ---------------------------------------------------------------------------------------
def test_pool_splits_never_put_the_test_demo_in_training_or_validation():
    demos = pick_and_place(9, seed=1)
    splits = pool_splits(demos, n_train=6, repeats=300, seed=3)
    tested = set()
    for sp in splits:
        names = [d.name for d in sp.train] + [sp.validation.name, sp.test.name]
        assert len(set(names)) == 8 and len(sp.train) == 6
        assert sp.test.name not in names[:7] and all(d is not sp.test for d in sp.train)
        assert sp.truth is sp.test  # recorded data: the demo is its own truth
        tested.add(sp.test.name)
    assert tested == {d.name for d in demos}  # every demo is the test demo sometimes
    same = pool_splits(demos, 6, 300, seed=3)
    assert [s.test.name for s in same] == [s.test.name for s in splits]
    assert [s.test.name
            for s in pool_splits(demos, 6, 300, seed=4)] != [s.test.name for s in splits]


def test_pool_splits_need_enough_demos():
    demos = pick_and_place(7, seed=1)
    with pytest.raises(EvaluationError, match='7 demos cannot give 6 training.*at most 5'):
        pool_splits(demos, n_train=6)
    # too few for any n_train (2 at least): no n_train to lower to
    with pytest.raises(EvaluationError, match=r'3 demos cannot give 6 training \+ 1 validation '
                                              r'\+ 1 test demo; record more demos: 4 at least'):
        pool_splits(demos[:3], n_train=6)
    with pytest.raises(EvaluationError, match='repeats must be at least 1'):
        pool_splits(demos, n_train=4, repeats=0)


def test_pick_place_splits_are_extrapolation_scenes_and_repeat_by_seed():
    splits = task_splits('pick_place', repeats=4, seed=7)
    for sp in splits:
        assert len(sp.train) == 6 and sp.validation.name == 'validation' and sp.test.name == 'test'
        assert all(
            max(f.b[1] for f in d.frames.values()) < 0.0 for d in (*sp.train, sp.validation))
        assert max(f.b[1] for f in sp.test.frames.values()) > 0.1
        np.testing.assert_array_equal(sp.truth.times, sp.test.times)
    again = task_splits('pick_place', repeats=2, seed=7)  # split i does not depend on repeats
    for a, b in zip(again, splits):
        np.testing.assert_array_equal(a.test.states, b.test.states)
    with pytest.raises(EvaluationError, match='task must be one of'):
        task_splits('juggling')


def test_evaluate_never_fits_on_the_test_demo():
    seen = []

    class Spy:
        def __init__(self, train, validation):
            seen.append((tuple(train), validation))
            self.mean = np.mean([d.states[0] for d in train], axis=0)

        def predict(self, frame_poses, phases):
            return np.tile(self.mean, (len(phases), 1)), None

    splits = pool_splits(pick_and_place(8, seed=2), n_train=5, repeats=25, seed=0)
    evaluate(splits, [Method('spy', 'spy', Spy)], n_phases=11)
    assert len(seen) == 25
    for (train, validation), sp in zip(seen, splits):
        assert validation is sp.validation and sp.test is not validation
        assert all(d is not sp.test and d.name != sp.test.name for d in train)
    leaking = Split(0, (splits[0].test, *splits[0].train[1:]), splits[0].validation,
                    splits[0].test, splits[0].truth)
    with pytest.raises(EvaluationError,
                       match="split 0: the test demo 'demo_.' is also a training"):
        evaluate([leaking], [Method('spy', 'spy', Spy)])


# -- scoring --------------------------------------------------------------------------------------
def test_trajectory_errors_at_start_middle_end_and_on_average():
    truth = np.zeros((5, 3))
    mean = np.zeros((5, 3))
    mean[:, 0] = [0.01, 0.02, 0.03, 0.04, 0.05]
    np.testing.assert_allclose(trajectory_errors(mean, truth), [0.01, 0.03, 0.05, 0.03])
    q = np.array([0.0, 0.0, np.sin(0.3), np.cos(0.3)])
    truth7 = np.column_stack([truth, np.tile(q, (5, 1))])
    mean7 = np.column_stack([mean, np.tile(-q, (5, 1))])  # same rotation, other sign: distance 0
    mean7[2, 3:] = [0.0, 0.0, 0.0, 1.0]
    e = trajectory_errors(mean7, truth7)
    assert e.shape == (8,)
    np.testing.assert_allclose(e[:4], [0.01, 0.03, 0.05, 0.03])
    d_mid = np.linalg.norm(q - [0, 0, 0, 1])
    np.testing.assert_allclose(e[4:], [0.0, d_mid, 0.0, d_mid / 5], atol=1e-15)
    with pytest.raises(EvaluationError, match='differ in shape'):
        trajectory_errors(mean[:4], truth)
    with pytest.raises(EvaluationError, match='odd'):
        evaluate(task_splits('pick_place', repeats=1), _fast_methods('dmp'), n_phases=100)


@dataclass
class _Mode:
    weight: float
    mean: np.ndarray
    cov: np.ndarray = None


def test_multimodal_rules_closest_mode_and_top_weight_mode():
    """The paper's rule picks the mode nearest the truth, the honest rule the most probable one."""
    splits = task_splits('pick_place', repeats=3, seed=1)
    phases = np.linspace(0.0, 1.0, 11)

    class TwoModes:
        def __init__(self, train, validation):
            pass

        def predict_modes(self, frame_poses, phases):
            near = np.tile(frame_poses['object_a'].b + [0.0, 0.0, 0.1], (len(phases), 1))
            far = near + [0.0, 0.0, 1.0]
            return [_Mode(0.3, near), _Mode(0.7, far)]

    ev = evaluate(splits, [Method('two', 'two', TwoModes, multimodal=True)], n_phases=11)
    assert [r.label for r in ev.rows] == [f'two [{RULE_CLOSEST}]', f'two [{RULE_TOP}]']
    closest, top = ev.rows
    for k, sp in enumerate(splits):
        near = TwoModes(None, None).predict_modes(sp.test.frames, phases)[0].mean
        truth = states_at(sp.truth, phases)
        np.testing.assert_allclose(closest.errors[k], trajectory_errors(near, truth))
        np.testing.assert_allclose(top.errors[k], trajectory_errors(near + [0.0, 0.0, 1.0], truth))
    assert np.all(top.errors[:, 3] > closest.errors[:, 3] + 0.5)
    assert closest.fit_s is top.fit_s  # one fit, one prediction, two scores
    assert list(ev.example_predictions) == [r.label for r in ev.rows]


def test_the_closest_mode_of_seven_d_states_is_the_closest_in_position():
    # mode 0 is 1 cm off the truth with its quaternion turned away, mode 1 0.5 m off with the
    # truth's quaternion: closest is mode 0 (was mode 1, by the last column, the quaternion's)
    from tp_promp_ros.evaluation.protocol import _scored

    truth = np.c_[np.linspace(0.0, 0.5, 11)[:, None] * [1.0, 0.0, 0.0],
                  np.tile([0.0, 0.0, 0.0, 1.0], (11, 1))]
    near = truth + np.r_[0.01, 0, 0, 0, 0, 0, 0]
    near[:, 3:] = [0.0, 0.0, np.sin(0.5), np.cos(0.5)]
    far = truth + np.r_[0.5, 0, 0, 0, 0, 0, 0]
    method = Method('two', 'two', None, multimodal=True)
    scored = _scored(method, [_Mode(0.4, near), _Mode(0.6, far)], truth, None)
    (closest, closest_mean), (top, top_mean) = scored.values()
    assert closest_mean is near and top_mean is far
    assert closest[3] == pytest.approx(0.01) and top[3] == pytest.approx(0.5)


def test_the_same_seed_gives_the_same_table_and_another_seed_another():
    methods = _fast_methods('tp-promp', 'promp', 'tp-gmm', 'dmp')
    a = evaluate(task_splits('pick_place', repeats=2, seed=11), methods)
    b = evaluate(task_splits('pick_place', repeats=2, seed=11), methods)
    c = evaluate(task_splits('pick_place', repeats=2, seed=12), methods)
    for ra, rb in zip(a.rows, b.rows):
        np.testing.assert_array_equal(ra.errors, rb.errors)
    assert format_markdown(a, timing=False) == format_markdown(b, timing=False)
    assert format_csv(a, timing=False) == format_csv(b, timing=False)
    assert format_markdown(a, timing=False) != format_markdown(c, timing=False)
    # timing columns are measured: present, positive, and the only part that may differ
    assert all(np.all(r.fit_s > 0) and np.all(r.predict_s > 0) for r in a.rows)


def test_tables_hold_the_rows_numbers_in_table_units():
    ev = evaluate(task_splits('pick_place', repeats=3, seed=2), _fast_methods('tp-promp', 'dmp'))
    rows = list(csv.DictReader(io.StringIO(format_csv(ev))))
    assert [r['method'] for r in rows] == ['TP-ProMP', 'DMP'] and rows[0]['repeats'] == '3'
    for r, row in zip(rows, ev.rows):
        mean, sd = row.summary()
        assert float(r['average_mean_mm']) == pytest.approx(1e3 * mean[3], abs=5e-4)
        assert float(r['start_sd_mm']) == pytest.approx(1e3 * np.std(row.errors[:, 0], ddof=1),
                                                        abs=5e-4)
        assert float(r['fit_ms']) == pytest.approx(1e3 * row.fit_s.mean(), abs=5e-4)
    md = _table('\n'.join(format_markdown(ev)))
    assert md['DMP'][3] == pytest.approx(1e3 * ev.row('DMP').summary()[0][3], abs=0.05)
    assert len(md['TP-ProMP']) == 4 + 2


def test_tp_promp_pins_start_and_end_better_than_every_baseline_on_pick_place():
    """
    TP-ProMP's frames carry the start and end to the new objects.

    The frame-less baselines place them by world-axis offsets that ignore the objects' yaw (the
    paper's heuristic), TP-GMM's regression is coarser.
    """
    ev = evaluate(task_splits('pick_place', repeats=6, seed=0),
                  _fast_methods('tp-promp', 'promp', 'tp-gmm', 'dmp'))
    tp = ev.row('TP-ProMP').summary()[0]
    for row in ev.rows[1:]:
        other = row.summary()[0]
        assert tp[0] < other[0] and tp[2] < other[2], row.label
    assert tp[0] < 0.03 and tp[2] < 0.035


def test_the_auto_row_finds_the_pair_frame_of_shooting_on_the_training_demos():
    """
    The stroke is aimed from the puck at the net.

    Leave-one-demo-out on the training demos finds a frame set holding the puck->net frame and so
    beats own frames; the row is as good as the best fixed frame set.
    """
    splits = task_splits('shooting', n_train=6, repeats=2, seed=4)
    methods = [standard_methods(frames=f)['tp-promp'] for f in ('objects', 'selected', 'all')]
    methods = [replace(m, key=f, label=f) for m, f in zip(methods, ('objects', 'selected', 'all'))]
    ev = evaluate(splits, methods + [standard_methods()['tp-promp-auto']])
    average = {r.label: r.summary()[0][3] for r in ev.rows}
    assert average['TP-ProMP auto (LOO)'] < 0.5 * average['objects']
    assert average['TP-ProMP auto (LOO)'] < 1.1 * min(average['selected'], average['all'])


# -- the command ----------------------------------------------------------------------------------
def _run(*args, timeout=120):
    return subprocess.run([sys.executable, '-m', 'tp_promp_ros.cli', 'evaluate', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and data.endswith(b'IEND\xaeB`\x82')
    return struct.unpack('>II', data[16:24]), len(data)


def test_evaluate_command_on_a_task_prints_and_writes_the_table_and_figures(tmp_path):
    proc = _run('--task', 'pick_place', '--repeats', '2', '--seed', '3', '--out', str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    rows = _table(proc.stdout)
    assert list(rows) == [
        'TP-ProMP', 'TP-ProMP auto (LOO)', f'TP-ProMP mixture (2 modes) [{RULE_CLOSEST}]',
        f'TP-ProMP mixture (2 modes) [{RULE_TOP}]', 'ProMP + start/end', 'TP-GMM (time-based)',
        'DMP'
    ]
    assert all(len(v) == 6 and all(x >= 0 for x in v) for v in rows.values())
    assert rows['TP-ProMP auto (LOO)'][4] > rows['TP-ProMP'][
        4]  # fit ms: it validates 15 candidates
    assert '2 random splits (seed 3) of 6 training, 1 validation and 1 test demo' in proc.stdout
    assert '2/2 splits' in proc.stderr
    # the printed table is the markdown file; the CSV file holds the same means
    md = (tmp_path / 'evaluation.md').read_text()
    assert md.strip() in proc.stdout
    table = {
        r['method']: r
        for r in csv.DictReader(io.StringIO((tmp_path / 'evaluation.csv').read_text()))
    }
    assert float(table['DMP']['average_mean_mm']) == pytest.approx(rows['DMP'][3], abs=0.051)
    for name in ('evaluation_predictions.png', 'evaluation_errors.png'):
        (w, h), size = _png_size(tmp_path / name)
        assert 500 <= w <= 1400 and 250 <= h <= 700 and 10_000 < size < 200_000


def test_evaluate_command_on_bags_and_as_csv(tmp_path):
    proc = _run('--bags', str(SAMPLE_BAGS), '--repeats', '2', '--methods', 'tp-promp', 'dmp',
                '--format', 'csv', '--no-plot', '--out', str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert '8 demos from' in proc.stdout and 'against the recorded test demo' in proc.stdout
    lines = proc.stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith('method,repeats,'))
    printed = list(csv.DictReader(io.StringIO('\n'.join(lines[header:header + 3]))))
    assert [r['method'] for r in printed] == ['TP-ProMP', 'DMP']
    assert (tmp_path / 'evaluation.csv').read_text().splitlines()[:3] == lines[header:header + 3]
    assert not (tmp_path / 'evaluation_errors.png').exists()


def _evaluate_in_process(capsys, *args):
    """Return the exit code and stderr of ``tp-promp evaluate`` run by its main() here."""
    from tp_promp_ros.cli import main
    try:
        code = main(['evaluate', *args])
    except SystemExit as e:  # argparse's errors
        code = e.code
    return code, capsys.readouterr().err


def test_evaluate_command_errors_are_one_line(tmp_path, capsys):
    # in process: an exception main() lets through fails the test as a traceback would
    for args, word in ((['--task', 'pick_place', '--repeats',
                         '0'], 'repeats'), (['--bags', str(tmp_path / 'none')], 'not a directory'),
                       (['--bags', str(SAMPLE_BAGS), '--n-train', '7'], 'at most 6'), ([
                           '--task', 'pick_place', '--repeats', '1', '--start-frame', 'cup',
                           '--methods', 'dmp'
                       ], 'cup')):
        code, stderr = _evaluate_in_process(capsys, *args, '--out', str(tmp_path / 'out'))
        err = stderr.strip().splitlines()
        assert code == 1 and err[-1].startswith(
            'tp-promp: error: ') and word in err[-1], stderr
    code, stderr = _evaluate_in_process(capsys, '--task', 'pick_place', '--methods', 'kmp')
    assert code == 2 and 'invalid choice' in stderr


def test_pouring_splits_are_7d_and_follow_the_task_default_training_size():
    from tp_promp_ros.datasets.synthetic_tasks import task_split
    sp = task_splits('pouring', repeats=1, seed=0)[0]
    assert sp.test.dim == 7 and sp.validation.dim == 7
    assert all(isinstance(p, RigidTransform) for p in sp.test.frames.values())
    assert isinstance(sp.validation, Demo) and len(sp.train) == len(task_split('pouring', 0).train)
    assert len(task_splits('pouring', n_train=3, repeats=1)[0].train) == 3
