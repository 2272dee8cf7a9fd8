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
The house's directions: the core stays ROS-free and leans on nothing built around it.

Neither the core nor the nodes lean on the rooms built around them (data sets,
evaluation, test harness, examples).
"""

import ast
from pathlib import Path
import pkgutil
import subprocess
import sys

import tp_promp_ros.core as core

PACKAGE = Path(__file__).resolve().parents[1] / 'tp_promp_ros'
#: Rooms beside the method: they may use core/ and nodes/, never the other way round.
SIDE_ROOMS = ('datasets', 'evaluation', 'testing', 'examples')


def test_core_modules_import_no_ros_and_no_plotting():
    names = sorted(m.name for m in pkgutil.walk_packages(core.__path__, 'tp_promp_ros.core.'))
    assert 'tp_promp_ros.core.tppromp' in names and 'tp_promp_ros.core.preprocess.dtw' in names
    code = ('import importlib, sys\n'
            f'for n in {names!r}: importlib.import_module(n)\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosbags', 'geometry_msgs', 'nav_msgs', 'matplotlib', 'sklearn'))\n"
            "bad += sorted(m for m in sys.modules if m.split('.')[:2] in "
            f"[['tp_promp_ros', r] for r in {SIDE_ROOMS!r}])\n"
            'print(bad); sys.exit(1 if bad else 0)\n')
    run = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr


def _imported_modules(path, package=PACKAGE):
    """
    Absolute names of every module a file imports, lazy ones included.

    Relative imports are resolved against ``package``.
    """
    parts = list(path.relative_to(package.parent).with_suffix('').parts)
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = parts[:len(parts) - node.level] if node.level else []
            mod = '.'.join(base + ([node.module] if node.module else []))
            out.add(mod)
            out.update(f'{mod}.{a.name}' for a in node.names)
    return out


def test_core_and_nodes_never_import_the_side_rooms():
    files = (sorted((PACKAGE / 'core').rglob('*.py'))
             + sorted((PACKAGE / 'nodes').rglob('*.py')))
    assert len(files) > 20
    wrong = {f'{f.relative_to(PACKAGE)} imports {m}' for f in files for m in _imported_modules(f)
             if m.split('.')[:2] in [['tp_promp_ros', r] for r in SIDE_ROOMS]}
    assert not wrong, sorted(wrong)


def test_the_direction_check_sees_relative_and_lazy_imports(tmp_path):
    """The checker itself: a lazy, relative import of a side room from a node module is seen."""
    probe = tmp_path / 'tp_promp_ros' / 'nodes' / 'example.py'
    probe.parent.mkdir(parents=True)
    probe.write_text('import numpy\n\ndef f():\n'
                     '    from ..datasets.synthetic import pick_and_place\n')
    names = _imported_modules(probe, tmp_path / 'tp_promp_ros')
    assert 'tp_promp_ros.datasets.synthetic' in names and 'numpy' in names


def test_the_predictor_starts_without_loading_rosbags():
    # it reads no bags: rosbags cost every predictor start about 0.25 s of CPU
    code = ('import sys\nimport tp_promp_ros.nodes.predictor_node\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] == 'rosbags')\n"
            'print(bad); sys.exit(1 if bad else 0)\n')
    run = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
