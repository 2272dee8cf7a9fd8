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
`tp-promp demo`, the main job.

Exit code, printed error table, the figure; and its error path.
"""

from pathlib import Path
import re
import struct
import subprocess
import sys

import numpy as np
import pytest
from tp_promp_ros.core.errors import DemoError

ROOT = Path(__file__).resolve().parent.parent
ROW = re.compile(r'^(TP-ProMP|TP-ProMP \+ via-point|global ProMP \+ start/end)'
                 r'\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+(-|[\d.]+)$')


def _run(*args, timeout=120):
    return subprocess.run([sys.executable, '-m', 'tp_promp_ros.cli', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def _table(stdout):
    rows = {}
    for line in stdout.splitlines():
        m = ROW.match(line.strip())
        if m:
            via = None if m.group(5) == '-' else float(m.group(5))
            rows[m.group(1)] = dict(start=float(m.group(2)), end=float(m.group(3)),
                                    mean=float(m.group(4)), via=via)
    return rows


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo_out')
    proc = _run('demo', '--out', str(out))
    return proc, out


def test_demo_exits_zero_and_prints_the_error_table(demo_run):
    proc, _ = demo_run
    assert proc.returncode == 0, proc.stderr
    rows = _table(proc.stdout)
    assert set(rows) == {'TP-ProMP', 'TP-ProMP + via-point',
                         'global ProMP + start/end'}, proc.stdout
    tp, cond, glob = rows['TP-ProMP'], rows['TP-ProMP + via-point'], rows[
        'global ProMP + start/end']
    # TP-ProMP generalises to the held-out extrapolation scene: the start and end are pinned to
    # the objects (the ~1.7 cm per-demo offset jitter is the floor).  The global ProMP, pinned to
    # start and end points offset from the objects in world axes, misses both by the offsets'
    # unmodelled yaw and the whole object-shaped middle of the path.
    assert tp['start'] < 40 and tp['end'] < 40 and tp['mean'] < 80
    assert glob['mean'] > 100 and min(glob['start'], glob['end']) > 40
    assert min(glob['start'], glob['end']) > 2 * max(tp['start'], tp['end'])
    assert tp['mean'] < 0.25 * glob['mean']
    # conditioning passes through the via-point (std 5 mm) and stays a sane prediction
    assert cond['via'] is not None and cond['via'] < 10
    assert cond['mean'] < 80 and cond['start'] < 60 and cond['end'] < 60
    assert tp['via'] is None and glob['via'] is None
    assert 'extrapolation' in proc.stdout and 'object_a' in proc.stdout


def test_demo_writes_a_small_valid_png(demo_run):
    proc, out = demo_run
    png = out / 'tp_promp_demo.png'
    assert png.is_file() and f'figure: {png}' in proc.stdout
    data = png.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and data[12:16] == b'IHDR' and data.endswith(
        b'IEND\xaeB`\x82')
    width, height = struct.unpack('>II', data[16:24])
    assert 600 <= width <= 1400 and 250 <= height <= 700
    assert 10_000 < len(data) < 150_000


def test_run_demo_numbers_match_the_table_and_the_model_structure():
    from tp_promp_ros.cli import format_table
    from tp_promp_ros.cli import ROW_COND
    from tp_promp_ros.cli import ROW_GLOBAL
    from tp_promp_ros.cli import ROW_TP
    from tp_promp_ros.cli import run_demo
    res = run_demo()
    assert res['model'].frame_names == ('object_a', 'object_b') and res['model'].dim == 3
    tp_mean, tp_cov = res['tp']
    assert tp_mean.shape == (100, 3) and tp_cov.shape == (100, 3, 3)
    assert np.all(np.linalg.eigvalsh(tp_cov) > 0)
    # the conditioned model is more certain at the via-point than the unconditioned one
    k = 50
    assert np.trace(res['cond'][1][k]) < 0.5 * np.trace(tp_cov[k])
    e = res['errors']
    lines = format_table(e)
    assert len(lines) == 4 and lines[1].startswith(ROW_TP) and lines[3].startswith(ROW_GLOBAL)
    assert _table('\n'.join(lines))[ROW_COND]['via'] == pytest.approx(
        1e3 * e[ROW_COND].via, abs=0.06)
    # errors are measured against the held-out ground truth at the same phases
    truth_xyz = res['truth_xyz']
    assert np.allclose(truth_xyz[0], res['truth'].states[0]) and np.allclose(
        truth_xyz[-1], res['truth'].states[-1])
    assert e[ROW_TP].start == pytest.approx(np.linalg.norm(tp_mean[0] - truth_xyz[0]))


def test_bad_input_gives_one_line_error_and_nonzero_exit(tmp_path, capsys):
    from tp_promp_ros.cli import main
    # in process: an exception main() lets through fails the test as a traceback would
    assert main(['demo', '--no-plot', '--via-phase', '1.5']) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('tp-promp: error: ') and 'phase' in err[0]
    blocker = tmp_path / 'not_a_dir'
    blocker.write_text('x')
    assert main(['demo', '--out', str(blocker)]) == 1
    captured = capsys.readouterr()
    # before the work: nothing printed of it
    assert captured.err == f'tp-promp: error: --out {blocker}: exists and is not a directory\n'
    assert captured.out == ''
    (tmp_path / 'out' / 'evaluation_online.png').mkdir(parents=True)
    assert main(['evaluate', '--task', 'shooting', '--observe', '0.3', '--out',
                 str(tmp_path / 'out')]) == 1
    captured = capsys.readouterr()
    assert captured.err == (f'tp-promp: error: --out {tmp_path / "out"}: evaluation_online.png '
                            'exists and cannot be replaced (a directory, or not writable)\n')
    assert 'splits' not in captured.err
    assert not (tmp_path / 'out' / 'evaluation_online.md').exists()


def test_an_interrupted_command_says_so_in_one_line(monkeypatch, capsys):
    import tp_promp_ros.cli as cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, 'cmd_demo', interrupted)
    assert cli.main(['demo', '--no-plot']) == 130
    assert capsys.readouterr().err == 'tp-promp: interrupted\n'


def test_main_requires_a_command():
    from tp_promp_ros.cli import build_parser
    from tp_promp_ros.cli import main
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code == 2
    assert build_parser().parse_args(['demo']).out == Path('out')
    assert main(['demo', '--no-plot', '--via-std', '-1']) == 1


def _run_without(modules, *args):
    """
    Return the CLI in a process that cannot import ``modules``.

    As on an install without the extras.
    """
    code = (f'import sys\nfor m in {modules!r}: sys.modules[m] = None\n'
            'from tp_promp_ros.cli import main\nsys.exit(main(sys.argv[1:]))')
    return subprocess.run([sys.executable, '-c', code, *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize('module, args, message', [
    ('matplotlib', ['demo'], 'matplotlib is not installed (needed for the figures): pip install '
                             "matplotlib, or pip install 'tp_promp_ros[plot]'; or pass --no-plot"),
    ('sklearn', ['evaluate', '--task', 'pick_place', '--no-plot'],
     'scikit-learn is not installed (needed for the tp-gmm baseline): pip install scikit-learn, '
     "or pip install 'tp_promp_ros[evaluation]'; or leave tp-gmm out of --methods"),
    ('matplotlib', ['evaluate', '--task', 'pick_place', '--methods', 'tp-promp'],
     'matplotlib is not installed (needed for the figures): pip install matplotlib, or pip '
     "install 'tp_promp_ros[plot]'; or pass --no-plot"),
])
def test_a_missing_extra_is_named_with_its_install_command_before_any_work(
        tmp_path, module, args, message):
    out_dir = tmp_path / 'out'
    proc = _run_without([module], *args, '--out', str(out_dir))
    assert proc.returncode == 1 and proc.stderr.strip() == f'tp-promp: error: {message}'
    assert proc.stdout == '' and not out_dir.exists()          # nothing computed or written


def test_without_the_extras_what_needs_neither_still_runs(tmp_path):
    demo = _run_without(['matplotlib', 'sklearn'], 'demo', '--no-plot')
    assert demo.returncode == 0, demo.stderr
    assert set(_table(demo.stdout)) == {'TP-ProMP', 'TP-ProMP + via-point',
                                        'global ProMP + start/end'}
    evaluation = _run_without(['matplotlib', 'sklearn'], 'evaluate', '--task', 'pick_place',
                              '--repeats', '2', '--methods', 'tp-promp', 'promp', '--no-plot',
                              '--out', str(tmp_path))
    assert evaluation.returncode == 0, evaluation.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['evaluation.csv', 'evaluation.md']
    assert '| TP-ProMP |' in evaluation.stdout and '| ProMP + start/end |' in evaluation.stdout


@pytest.mark.parametrize('args, message', [
    (['demo', '--no-plot', '--via-std', '1e200'
      ], r'via-point std: 1e\+200 m lies outside the accepted range'),
    (['evaluate', '--task', 'pick_place', '--seed', '-1', '--repeats', '1', '--no-plot'
      ], r'argument --seed: expected an integer in \[0, '),
    ([
        'evaluate', '--task', 'pick_place', '--repeats', '1', '--no-plot', '--methods', 'promp',
        '--via-std', '1e200'
    ], r'via-point std: 1e\+200 m lies outside the accepted range'),
    (['demo', '--no-plot', '--via-shift', '1e300', '0', '0'
      ], r'via-point position: 1e\+300 m lies outside'),
    (['demo', '--no-plot', '--phases', '100000000'
      ], r'argument --phases: expected an integer in \[2, 100000\]'),
    (['evaluate', '--task', 'pick_place', '--n-rbf', '5000'
      ], r'argument --n-rbf: expected an integer in \[0, 200\]'),
    (['evaluate', '--bags', '.', '--sample-rate', '-12'
      ], r'argument --sample-rate: --sample-rate must be 0 \(the header stamps\) or the '),
    (['evaluate', '--bags', '.', '--sample-rate', 'fast'
      ], r"argument --sample-rate: expected a number of Hz, got 'fast'"),
    (['evaluate', '--bags', '.', '--motion-threshold', '-1'  # was taken: the motion at sample 0
      ], r'argument --motion-threshold: --motion-threshold must be a positive distance in '
         r'metres, got -1.0'),
    # refused before the work, not ignored nor failing after it
    (['evaluate', '--task', 'pick_place', '--observe', '0.3', '--sample-rate', '30',
      '--orientation'], r'--orientation, --sample-rate: options of --bags, not of --task'),
    (['evaluate', '--task', 'pick_place', '--observe', '0.3', '--format', 'csv'
      ], r"--format csv is the comparison's; --observe writes markdown"),
    (['evaluate', '--task', 'pick_place', '--phases', '4'
      ], r'--phases must be odd, so phase 0.5 is one, got 4'),
    (['evaluate', '--task', 'pick_place', '--n-modes', '0'
      ], r'argument --n-modes: expected an integer in \[1, 50\]'),
    # was the promp method's failure on split 0, after the others' fits, listing no frame
    (['evaluate', '--task', 'pick_place', '--end-frame', 'nope'
      ], r"--end-frame 'nope' is not a frame of the demos; they have \['object_a', 'object_b'\]"),
    (['evaluate', '--bags', '.', '--object-topic', 'a=/a/pose', '--object-topic', 'a=/b/pose'
      ], r'--object-topic: frame\(s\) a given more than once'),
])
def test_out_of_range_arguments_end_in_one_line_errors_not_tracebacks(
        tmp_path, capsys, args, message):
    """
    Exit 1 for a TP-ProMP error, 2 for an argument argparse refuses.

    Either way one line, no traceback.
    """
    try:
        code = main_code(args + ['--out', str(tmp_path)])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code in (1, 2) and 'Traceback' not in err
    assert re.search(message, err), err
    assert len([line for line in err.splitlines() if 'error:' in line]) == 1


def main_code(args):
    from tp_promp_ros.cli import main
    return main(args)


def test_evaluate_reads_bags_at_the_tracker_rate_with_sample_rate(tmp_path):
    """--sample-rate reaches the bag reader: sample i at i / rate s, as learner_node's."""
    from msg_adapters.bags import demo_bag_messages, write_bag
    from tp_promp_ros.cli import load_bag_demos
    from tp_promp_ros.datasets.realistic import realistic_recordings

    rec = realistic_recordings('pick_place', 1, seed=5, rate_hz=12.0)[0]
    topics = {f: f'/{f}/pose' for f in rec.frames}
    write_bag(tmp_path / 'bag', demo_bag_messages(rec, object_topics=topics))
    stamped, = load_bag_demos(tmp_path, '/gripper/pose', topics)
    timed, = load_bag_demos(tmp_path, '/gripper/pose', topics, sample_rate=12.0)
    assert rec.repeated > 0 and len(stamped.times) == len(rec.times) - rec.repeated
    np.testing.assert_allclose(timed.times, rec.truth.times, atol=1e-12)
    # a rate that makes the recording too short says it came from the rate
    with pytest.raises(DemoError, match=r"field 'duration': .* s lies outside .* \(the "
                                        r'times from sample_rate 1e\+06 Hz: message i at i / '
                                        r'1e\+06 s\)'):
        load_bag_demos(tmp_path, '/gripper/pose', topics, sample_rate=1e6)
