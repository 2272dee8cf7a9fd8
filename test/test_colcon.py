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
`colcon build` of the package into a temporary workspace, and `ros2 run` of an installed node.

PyPI has no ros2cli, so `ros2 run PKG EXE ARGS` is played by its core: look
up the package prefix in the ament index of the sourced workspace and exec
lib/PKG/EXE (ROS2RUN below).  The package sources are copied, so the build
never writes into the repository.
"""

import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest
from rcl_interfaces.srv import GetParameters
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.synthetic import pick_and_place
from tp_promp_ros.testing.client import call
from tp_promp_ros.testing.launch import NodeProcess

REPO = Path(__file__).resolve().parents[1]
PACKAGE_FILES = [
    'setup.py',
    'setup.cfg',
    'package.xml',
    'resource',
    'config',
    'launch',
    'rviz',
    'tp_promp_ros',
    'msg_adapters',
]
EXECUTABLES = ['learner_node', 'predictor_node', 'bag_replay']
ROS2RUN = """
import os, sys
from ament_index_python.packages import get_package_prefix
pkg, exe, *args = sys.argv[1:]
path = os.path.join(get_package_prefix(pkg), 'lib', pkg, exe)
os.execv(path, [path, *args])
"""
VENV_BIN = Path(sys.executable).parent


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    ws = tmp_path_factory.mktemp('colcon') / 'ws'
    src = ws / 'src' / 'tp_promp_ros'
    src.mkdir(parents=True)
    for name in PACKAGE_FILES:
        item = REPO / name
        if item.is_dir():
            shutil.copytree(
                item,
                src / name,
                ignore=shutil.ignore_patterns('__pycache__', '*.pyc', 'sample_bags'),
            )
        else:
            shutil.copy2(item, src / name)
    env = {**os.environ, 'PATH': f'{VENV_BIN}{os.pathsep}{os.environ["PATH"]}'}
    build = subprocess.run(
        [str(VENV_BIN / 'colcon'), 'build'],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    assert 'Summary: 1 package finished' in build.stdout
    return ws


def sourced(ws, command):
    """Return a bash command line run in the sourced workspace (this repository off PYTHONPATH)."""
    return ['-c', f'set +u; source {ws}/install/setup.bash && {command}']


def test_install_layout(workspace):
    prefix = workspace / 'install' / 'tp_promp_ros'
    for exe in EXECUTABLES:
        assert os.access(prefix / 'lib' / 'tp_promp_ros' / exe, os.X_OK), exe
    share = prefix / 'share' / 'tp_promp_ros'
    assert sorted(p.name for p in (share / 'config').iterdir()) == [
        'learner.yaml',
        'predictor.yaml',
    ]
    assert (share / 'package.xml').is_file()
    assert [p.name for p in (share / 'launch').iterdir()] == ['tp_promp.launch.py']
    assert [p.name for p in (share / 'rviz').iterdir()] == ['tp_promp.rviz']
    assert (
        prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'tp_promp_ros'
    ).is_file()


def test_ros2_run_predictor_with_the_installed_params_file(workspace, tmp_path, node):
    model = tmp_path / 'model.npz'
    save_model(TPProMP.fit(pick_and_place(4, seed=9), basis=Basis(n_rbf=6), learner='ridge'),
               model)
    (tmp_path / 'ros2run.py').write_text(ROS2RUN)
    share = workspace / 'install' / 'tp_promp_ros' / 'share' / 'tp_promp_ros'
    env = {'PYTHONPATH': ''}
    probe = (
        f'{sys.executable} -c "import tp_promp_ros.nodes.predictor_node as m; print(m.__file__)"'
    )
    where = subprocess.run(
        ['bash', *sourced(workspace, probe)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, **env},
    )
    assert where.stdout.startswith(str(workspace / 'install')), where.stdout + where.stderr

    run = (
        f'exec {sys.executable} {tmp_path / "ros2run.py"} tp_promp_ros predictor_node --ros-args '
        f'--params-file {share / "config" / "predictor.yaml"} -p model_path:={model} '
        '-p pose_timeout:=2.5'
    )
    proc = NodeProcess(sourced(workspace, run), executable='bash', env=env, cwd=tmp_path)
    try:
        ready = proc.wait_for('^READY', timeout=30)
        assert (
            ready
            == f'READY /predictor_node model={model} objects=object_a,object_b '
            'frames=object_a,object_b'
        )
        assert proc.lines_matching(
            r"loaded model .*: objects on \{'object_a': '/object_a/pose', 'object_b': "
            r"'/object_b/pose'\}"
        )
        names = ['pose_timeout', 'max_rate', 'pose_qos_reliability', 'pose_topics.object_b']
        values = call(
            node,
            GetParameters,
            '/predictor_node/get_parameters',
            GetParameters.Request(names=names),
        ).values
        assert [
            values[0].double_value,
            values[1].double_value,
            values[2].string_value,
            values[3].string_value,
        ] == [2.5, 50.0, 'reliable', '/object_b/pose']
        assert proc.stop() == 0
    finally:
        proc.kill()
