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

"""The core passes mypy with the project's configuration (setup.cfg, section [mypy])."""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]


def run_mypy(*args):
    """Run mypy from the repository root; return the finished process."""
    return subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', 'setup.cfg', '--no-incremental', *args],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )


def test_core_passes_mypy():
    run = run_mypy()
    assert run.returncode == 0, run.stdout + run.stderr
    assert 'Success: no issues found' in run.stdout


def test_mypy_config_rejects_a_wrong_type(tmp_path):
    # The same configuration does flag a type error, so a pass above means something.
    bad = tmp_path / 'bad.py'
    bad.write_text('from tp_promp_ros.core.frames import quat_left_matrix\n'
                   "quat_left_matrix(q='not a quaternion', extra=1)\n")
    run = run_mypy(str(bad))
    assert run.returncode == 1 and 'bad.py:2: error' in run.stdout, run.stdout + run.stderr
