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

"""ament_pep257 (the docstring conventions of ROS 2 packages) over the whole package."""

from ament_pep257.main import main

from test_flake8 import LINTED
from test_flake8 import ROOT


def test_pep257(capsys):
    rc = main(argv=[str(ROOT / p) for p in LINTED])
    out = capsys.readouterr()
    assert rc == 0, f'docstring errors:\n{out.out}{out.err}'
