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
package.xml is well-formed XML and a valid package format 3 manifest.

ament_xmllint validates against the schema named in the file's xml-model line, which
needs the network and a wheel PyPI does not have; catkin_pkg (what colcon and rosdep
read package.xml with) checks the format instead, here.
"""

import xml.etree.ElementTree as ET

from catkin_pkg.package import InvalidPackage
from catkin_pkg.package import parse_package
import pytest

from test_flake8 import ROOT


def test_package_xml_is_well_formed_format_3():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    package = parse_package(str(ROOT / 'package.xml'))
    assert package.name == 'tp_promp_ros' and package.package_format == 3
    assert [e.content for e in package.exports if e.tagname == 'build_type'] == ['ament_python']


def test_the_manifest_check_rejects_an_invalid_manifest(tmp_path):
    bad = tmp_path / 'package.xml'
    bad.write_text((ROOT / 'package.xml').read_text().replace('<name>tp_promp_ros</name>', ''))
    with pytest.raises(InvalidPackage):
        parse_package(str(bad))
