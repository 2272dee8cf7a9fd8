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
The package's share directory (config/, package.xml), wherever the package is installed.

``python -m tp_promp_ros.share learner.yaml`` prints the installed config file's path, so a command
line
can name it from any directory: ``--params-file "$(python -m tp_promp_ros.share learner.yaml)"``.
"""

from pathlib import Path
import sys

PKG = 'tp_promp_ros'


def share_dir():
    """
    Return the share directory.

    Colcon install (ament index), pip install (sys.prefix/share), or the source tree.
    """
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PKG))
    except (LookupError, OSError, ValueError):   # not indexed, or AMENT_PREFIX_PATH unset
        pass
    for candidate in (Path(sys.prefix) / 'share' / PKG, Path(__file__).resolve().parents[1]):
        if (candidate / 'package.xml').is_file() and (candidate / 'config').is_dir():
            return candidate
    raise FileNotFoundError(f'{PKG} share directory (package.xml + config/) not found')


def config_file(name):
    """Return the package's file config/<name>, e.g. name ``'predictor.yaml'``."""
    path = share_dir() / 'config' / name
    if not path.is_file():
        raise FileNotFoundError(f'config file {path} not found')
    return path


if __name__ == '__main__':
    if len(sys.argv) != 2:
        sys.exit('usage: python -m tp_promp_ros.share CONFIG_FILE   (e.g. learner.yaml)')
    try:
        print(config_file(sys.argv[1]))
    except FileNotFoundError as exc:
        sys.exit(str(exc))
