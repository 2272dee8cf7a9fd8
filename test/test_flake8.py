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

"""ament_flake8 over the whole package, at the line length setup.cfg's [flake8] section sets."""

from configparser import ConfigParser
from pathlib import Path

from ament_flake8.main import main_with_errors

ROOT = Path(__file__).resolve().parent.parent
#: What the linters check: every Python file of the package, its tests, benches and launch file.
LINTED = ('tp_promp_ros', 'msg_adapters', 'test', 'bench', 'launch', 'setup.py')


def line_length():
    """Return setup.cfg's [flake8] max-line-length (99, as ament uses)."""
    config = ConfigParser()
    config.read(ROOT / 'setup.cfg')
    return config.getint('flake8', 'max-line-length')


def test_setup_cfg_sets_aments_line_length():
    assert line_length() == 99


def test_flake8():
    rc, errors = main_with_errors(
        argv=['--linelength', str(line_length()), *(str(ROOT / p) for p in LINTED)])
    assert rc == 0, f'{len(errors)} code style error(s) / warning(s):\n' + '\n'.join(errors)
