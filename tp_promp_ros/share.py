"""The package's share directory (config/, package.xml), wherever the package is installed."""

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
