"""The core stays ROS-free: importing every core module loads neither rclpy, ROS messages nor matplotlib."""

import pkgutil
import subprocess
import sys

import tp_promp_ros.core as core


def test_core_modules_import_no_ros_and_no_plotting():
    names = sorted(m.name for m in pkgutil.walk_packages(core.__path__, 'tp_promp_ros.core.'))
    assert 'tp_promp_ros.core.tppromp' in names and 'tp_promp_ros.core.preprocess.dtw' in names
    code = ('import importlib, sys\n'
            f'for n in {names!r}: importlib.import_module(n)\n'
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'rosbags', 'geometry_msgs', 'nav_msgs', 'matplotlib', 'sklearn'))\n"
            'print(bad); sys.exit(1 if bad else 0)\n')
    run = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
