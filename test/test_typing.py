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

import configparser
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]


def test_core_passes_mypy_and_the_same_run_flags_a_planted_type_error(tmp_path):
    # One mypy run (about 7 s) over the configured files and a file with a type error: the
    # error is found, so the core's clean result means something.
    bad = tmp_path / 'bad.py'
    bad.write_text('from tp_promp_ros.core.frames import quat_left_matrix\n'
                   "quat_left_matrix(q='not a quaternion', extra=1)\n")
    # Files named on the command line replace the configuration's: name those too.
    config = configparser.ConfigParser()
    config.read(ROOT / 'setup.cfg')
    files = config['mypy']['files'].replace(',', ' ').split()
    run = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', 'setup.cfg', '--no-incremental',
         *files, str(bad)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    errors = [line for line in run.stdout.splitlines() if ': error' in line]
    assert run.returncode == 1 and errors, run.stdout + run.stderr
    assert all(line.startswith(str(bad)) for line in errors), run.stdout
    assert any(line.startswith(f'{bad}:2: error') for line in errors), run.stdout
