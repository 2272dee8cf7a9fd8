"""Where the ROS pipeline's files live: the embedded sample bags, the replay golden file, config files.

Sample bags (made by ``bench/make_sample_bags.py`` from the embedded sample
demos, see :mod:`tp_promp_ros.core.sample_data`):

- ``data/sample_bags/demos/demo_<i>``: one recorded demonstration each (mcap):
  the gripper on GRIPPER_TOPIC, both objects on OBJECT_TOPICS, all in FRAME_ID;
- ``data/sample_bags/object_poses``: a recorded object-pose stream (mcap) of
  a few scenes, one object moving at a time, for replay into the predictor.
"""

import sys
from pathlib import Path

PKG = 'tp_promp_ros'
PACKAGE_DIR = Path(__file__).resolve().parents[1]
SAMPLE_BAGS = PACKAGE_DIR / 'data' / 'sample_bags'
DEMO_BAGS = SAMPLE_BAGS / 'demos'
OBJECT_BAG = SAMPLE_BAGS / 'object_poses'
#: The golden predictions of replaying OBJECT_BAG (source tree only; see bench/make_sample_bags.py).
REPLAY_GOLDEN = PACKAGE_DIR.parent / 'test' / 'data' / 'replay_golden.json'

FRAME_ID = 'world'
GRIPPER_TOPIC = '/gripper/pose'
OBJECT_TOPICS = {'object_a': '/object_a/pose', 'object_b': '/object_b/pose'}


def share_dir():
    """The package's share directory (config/, package.xml): colcon install, pip install, or the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PKG))
    except (LookupError, OSError, ValueError):   # not indexed, or AMENT_PREFIX_PATH unset
        pass
    for candidate in (Path(sys.prefix) / 'share' / PKG, PACKAGE_DIR.parent):
        if (candidate / 'package.xml').is_file() and (candidate / 'config').is_dir():
            return candidate
    raise FileNotFoundError(f'{PKG} share directory (package.xml + config/) not found')


def config_file(name):
    """config/<name> of the package, e.g. config_file('predictor.yaml')."""
    path = share_dir() / 'config' / name
    if not path.is_file():
        raise FileNotFoundError(f'config file {path} not found')
    return path
