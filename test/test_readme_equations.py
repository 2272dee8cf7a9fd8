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

"""The README's table "Where each equation lives" names code that exists."""

import ast
from pathlib import Path
import re

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / 'tp_promp_ros'


def equation_table():
    """Return the table's (paper, [`path: name`, ...]) rows."""
    readme = (REPO / 'README.md').read_text()
    section = readme[readme.index('Where each equation lives:'):]
    lines = section[section.index('| paper | code |'):].splitlines()[2:]
    rows = []
    for line in lines:
        if not line.startswith('|'):
            break
        paper, code = (cell.strip() for cell in line.strip('|').rsplit('|', 1))
        rows.append((paper, re.findall(r'`([^`]+)`', code)))
    return rows


def defines(path, dotted):
    """Tell whether the module at ``path`` defines ``dotted`` (a def, a class or Class.method)."""
    scope = ast.parse(path.read_text()).body
    for part in dotted.split('.'):
        found = [
            n for n in scope
            if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and n.name == part
        ]
        if not found:
            return False
        scope = found[0].body
    return True


def test_the_table_has_the_method_rows():
    rows = equation_table()
    assert len(rows) >= 7
    assert all(refs for _, refs in rows), rows
    assert any('product of Gaussians' in paper for paper, _ in rows)


@pytest.mark.parametrize('paper, refs', equation_table())
def test_every_named_function_or_class_exists(paper, refs):
    for ref in refs:
        path, _, name = ref.partition(': ')
        assert name, f'{paper}: {ref!r} is not `path: name`'
        module = PACKAGE / path
        assert module.is_file(), f'{paper}: {path} does not exist'
        assert defines(module, name), f'{paper}: {path} defines no {name}'


def test_the_check_finds_a_missing_name():
    tppromp = PACKAGE / 'core' / 'tppromp.py'
    assert defines(tppromp, 'TPProMP.predict')
    assert not defines(tppromp, 'TPProMP._stack_local')
    assert not defines(tppromp, 'no_such_function')


def test_the_error_types_the_readme_names_are_the_cores():
    import tp_promp_ros.core as core
    readme = (REPO / 'README.md').read_text()
    sentence = readme[readme.index('Every error on bad input subclasses'):]
    sentence = sentence[:sentence.index('.\n')]
    names = re.findall(r'`(\w+Error)`', sentence[sentence.index('was wrong:'):])
    assert len(names) >= 6, names
    for name in names:
        error = getattr(core, name)  # importable as `from tp_promp_ros.core import ...`
        assert issubclass(error, core.TPProMPError) and name in core.__all__
