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
Every Python file opens with the copyright line and the Apache-2.0 header.

The form is the one ament_copyright accepts for the apache2 license (its wheel is not on
PyPI, so the header is compared here): after an optional shebang, the copyright line
'Copyright YEAR tp_promp_ros maintainers', then the license text, each line commented.
"""

from pathlib import Path
import re

from test_flake8 import LINTED
from test_flake8 import ROOT

COPYRIGHT = re.compile(r'# Copyright (\d{4})(-\d{4})? tp_promp_ros maintainers')
APACHE_2 = """#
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
# limitations under the License.""".split('\n')


def python_files():
    """Return every .py file the linters check, sorted."""
    files = []
    for p in LINTED:
        path = ROOT / p
        files += [path] if path.is_file() else sorted(path.rglob('*.py'))
    return sorted(f for f in files if '.egg-info' not in str(f))


def header_problem(path):
    """Return what is wrong with the header of path, or None."""
    lines = Path(path).read_text().split('\n')
    if lines and lines[0].startswith('#!'):
        lines = lines[1:]
    if not lines or not COPYRIGHT.fullmatch(lines[0]):
        return f'first line {lines[0] if lines else ""!r} is not the copyright line'
    if lines[1:1 + len(APACHE_2)] != APACHE_2:
        return 'the Apache-2.0 license header does not follow the copyright line'
    return None


def test_the_header_check_finds_a_missing_or_altered_header(tmp_path):
    good = tmp_path / 'good.py'
    good.write_text('#!/usr/bin/env python3\n# Copyright 2026 tp_promp_ros maintainers\n'
                    + '\n'.join(APACHE_2) + '\n\nx = 1\n')
    assert header_problem(good) is None
    bare = tmp_path / 'bare.py'
    bare.write_text('x = 1\n')
    assert 'copyright line' in header_problem(bare)
    altered = tmp_path / 'altered.py'
    altered.write_text(good.read_text().replace('Version 2.0', 'Version 3.0'))
    assert 'license header' in header_problem(altered)


def test_copyright():
    files = python_files()
    assert len(files) > 50
    problems = [f'{f.relative_to(ROOT)}: {p}' for f in files if (p := header_problem(f))]
    assert not problems, '\n'.join(problems)
