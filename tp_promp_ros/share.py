"""The package's share directory (config/, package.xml), wherever the package is installed.

``python -m tp_promp_ros.share learner.yaml`` prints the installed config file's path, so a command line
can name it from any directory: ``--params-file "$(python -m tp_promp_ros.share learner.yaml)"``.
"""

import sys
from pathlib import Path

PKG = 'tp_promp_ros'


def share_dir():
    """The share directory: colcon install (ament index), pip install (sys.prefix/share), or the source tree."""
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
    """config/<name> of the package, e.g. config_file('predictor.yaml')."""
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
