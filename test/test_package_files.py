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
The files a ROS user looks for: the launch file, the RViz config, package.xml and setup.py.

PyPI has no launch / launch_ros, so the launch file is checked statically
(its nodes, parameter files and arguments against setup.py and config/), and
parsed by launch_ros only where that is installed.  The RViz config is checked
against the topics predictor_node's source publishes.  The dependencies in
package.xml and setup.py are derived from the imports of the runtime sources.
"""

import ast
import importlib.metadata
import importlib.util
import os
from pathlib import Path
import runpy
import sys
from unittest import mock
import xml.etree.ElementTree as ET

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO / 'launch' / 'tp_promp.launch.py'
RVIZ_FILE = REPO / 'rviz' / 'tp_promp.rviz'
PREDICTOR_SOURCE = REPO / 'tp_promp_ros' / 'nodes' / 'predictor_node.py'
#: The predictor's ROS shell and its publishers (nodes/publishers.py).
PREDICTOR_SOURCES = (PREDICTOR_SOURCE, PREDICTOR_SOURCE.with_name('publishers.py'))
#: What runs on the robot: the nodes, the message adapters, the core, the package's top modules
#: and the launch file.  The side rooms (evaluation, datasets, ...) are not among them.
RUNTIME_SOURCES = [*sorted((REPO / 'tp_promp_ros' / 'nodes').glob('*.py')),
                   *sorted((REPO / 'msg_adapters').glob('*.py')),
                   *sorted((REPO / 'tp_promp_ros' / 'core').rglob('*.py')),
                   *sorted((REPO / 'tp_promp_ros').glob('*.py')), LAUNCH_FILE]
OWN_PACKAGES = {'tp_promp_ros', 'msg_adapters'}
#: rosdep keys of the non-ROS modules the runtime imports (and their pip distributions).
PIP_KEYS = {'numpy': ('python3-numpy', 'numpy'), 'scipy': ('python3-scipy', 'scipy'),
            'rosbags': ('python3-rosbags-pip', 'rosbags')}
#: ROS packages PyPI has no wheel of, so the installed distributions cannot tell.
ROS_WITHOUT_WHEELS = {'launch', 'launch_ros'}
#: exec_depends no source imports: `ros2 launch` itself, to run the launch file.
NOT_IMPORTED = {'ros2launch'}
#: Standard RViz 2 plugin classes (rviz_common panels, rviz_default_plugins displays, tools,
#: views, frame transformer); a display's value is the message type it shows (None: no topic).
RVIZ_PANELS = {f'rviz_common/{n}' for n in ('Displays', 'Selection', 'Tool Properties', 'Views',
                                            'Time')}
RVIZ_DISPLAYS = {
    'rviz_default_plugins/Grid': None, 'rviz_default_plugins/Axes': None,
    'rviz_default_plugins/TF': 'tf2_msgs/msg/TFMessage',
    'rviz_default_plugins/Path': 'nav_msgs/msg/Path',
    'rviz_default_plugins/PoseArray': 'geometry_msgs/msg/PoseArray',
    'rviz_default_plugins/Pose': 'geometry_msgs/msg/PoseStamped',
    'rviz_default_plugins/Marker': 'visualization_msgs/msg/Marker',
    'rviz_default_plugins/MarkerArray': 'visualization_msgs/msg/MarkerArray',
}
RVIZ_TOOLS = {f'rviz_default_plugins/{n}' for n in (
    'MoveCamera', 'Select', 'FocusCamera', 'Measure', 'Interact', 'PublishPoint', 'SetGoal',
    'SetInitialPose')}
RVIZ_VIEWS = {f'rviz_default_plugins/{n}' for n in ('Orbit', 'XYOrbit', 'TopDownOrtho', 'FPS')}
RVIZ_TRANSFORMERS = {'rviz_default_plugins/TF'}


# -- helpers --------------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def setup_kwargs():
    """Run setup.py in the repo; the keyword arguments it passes to setuptools.setup."""
    captured, cwd = {}, Path.cwd()
    with mock.patch('setuptools.setup', lambda **kwargs: captured.update(kwargs)):
        try:
            os.chdir(REPO)                 # setup.py globs relative to its directory
            runpy.run_path(str(REPO / 'setup.py'), run_name='__main__')
        finally:
            os.chdir(cwd)
    return captured


def entry_points(setup_kwargs):
    return {line.split('=')[0].strip() for line in setup_kwargs['entry_points']['console_scripts']}


def config(name):
    return yaml.safe_load((REPO / 'config' / name).read_text())


def call_name(node):
    return getattr(node.func, 'id', getattr(node.func, 'attr', None))


def module_strings(tree):
    """Module-level NAME = 'string' constants of a parsed source."""
    return {t.id: n.value.value for n in tree.body if isinstance(n, ast.Assign)
            for t in n.targets if isinstance(t, ast.Name) and isinstance(n.value, ast.Constant)}


def literal(node, constants):
    """Evaluate a string argument: a literal or a module constant."""
    if isinstance(node, ast.Name):
        return constants[node.id]
    return ast.literal_eval(node)


def keywords(call, constants):
    return {k.arg: literal(k.value, constants) for k in call.keywords
            if isinstance(k.value, (ast.Constant, ast.Name)) and k.arg}


# -- launch file ----------------------------------------------------------------------------------
def launch_nodes():
    """(package, executable, name, parameter override keys) of each Node in the launch file."""
    tree = ast.parse(LAUNCH_FILE.read_text())
    constants = module_strings(tree)
    nodes = []
    for call in (n for n in ast.walk(tree) if isinstance(n, ast.Call) and call_name(n) == 'Node'):
        kw = keywords(call, constants)
        params = next(k.value for k in call.keywords if k.arg == 'parameters')
        overrides = {literal(key, constants) for d in params.elts if isinstance(d, ast.Dict)
                     for key in d.keys}
        nodes.append((kw['package'], kw['executable'], kw['name'], overrides))
    return tree, nodes


def test_launch_file_starts_the_package_executables_with_its_config_files(setup_kwargs):
    tree, nodes = launch_nodes()
    assert sorted(n[1] for n in nodes) == ['learner_node', 'predictor_node']
    for package, executable, name, overrides in nodes:
        assert package == setup_kwargs['name'] and executable in entry_points(setup_kwargs)
        # each override is a parameter of that node's config file, or rclpy's use_sim_time
        declared = set(config(executable.replace('_node', '.yaml'))[name]['ros__parameters'])
        assert not overrides - declared - {'use_sim_time'}, executable
    files = {c.value for c in ast.walk(tree) if isinstance(c, ast.Constant)
             and isinstance(c.value, str) and c.value.endswith('.yaml')}
    assert files == {'learner.yaml', 'predictor.yaml'}
    assert all((REPO / 'config' / f).is_file() for f in files)
    # the predictor listens where the launched learner announces its models
    learner = next(n for n in nodes if n[1] == 'learner_node')
    assert config('predictor.yaml')['predictor_node']['ros__parameters']['model_topic'] == \
        f'/{learner[2]}/model'


def test_launch_file_uses_only_the_arguments_it_declares():
    tree = ast.parse(LAUNCH_FILE.read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]
    declared = [c.args[0].value for c in calls if call_name(c) == 'DeclareLaunchArgument']
    used = {c.args[0].value for c in calls if call_name(c) == 'LaunchConfiguration'}
    assert len(declared) == len(set(declared)) and used == set(declared)
    assert {'bag_path', 'model_path', 'use_sim_time'} <= used


def test_setup_installs_the_launch_and_rviz_files(setup_kwargs):
    installed = {Path(dest) / Path(f).name for dest, files in setup_kwargs['data_files']
                 for f in files}
    share = Path('share') / setup_kwargs['name']
    assert share / 'launch' / LAUNCH_FILE.name in installed
    assert share / 'rviz' / RVIZ_FILE.name in installed
    assert {share / 'config' / 'learner.yaml', share / 'config' / 'predictor.yaml'} <= installed


def test_launch_file_parses_with_launch_ros():
    pytest.importorskip('launch_ros', reason='launch_ros is not on PyPI (ROS installs only); '
                                             'the static checks above cover the launch file')
    from launch import LaunchContext
    from launch.utilities import normalize_to_list_of_substitutions
    from launch.utilities import perform_substitutions
    from launch_ros.actions import Node

    def text(value):                      # a string, or substitutions that give one
        return perform_substitutions(LaunchContext(), normalize_to_list_of_substitutions(value))

    spec = importlib.util.spec_from_file_location('tp_promp_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    nodes = [e for e in description.entities if isinstance(e, Node)]
    assert sorted((text(n.node_package), text(n.node_executable)) for n in nodes) == \
        [('tp_promp_ros', 'learner_node'), ('tp_promp_ros', 'predictor_node')]
    names = {a.name for a in description.get_launch_arguments()}
    assert names == {'bag_path', 'model_path', 'use_sim_time', 'learner_params',
                     'predictor_params'}


# -- RViz config ----------------------------------------------------------------------------------
def predictor_publishers():
    """Topic -> (message type, latched) of each publisher in predictor_node's sources."""
    trees = [ast.parse(source.read_text()) for source in PREDICTOR_SOURCES]
    types = {a.asname or a.name: f'{n.module.replace(".", "/")}/{a.name}' for tree in trees
             for n in tree.body
             if isinstance(n, ast.ImportFrom) and n.module and n.module.endswith('.msg')
             for a in n.names}
    calls = [n for tree in trees for n in ast.walk(tree) if isinstance(n, ast.Call)]
    (node_name,) = [c.args[0].value for c in calls if call_name(c) == '__init__' and c.args
                    and isinstance(c.args[0], ast.Constant)]
    publishers = {}
    for c in calls:
        if call_name(c) == 'create_publisher' and isinstance(c.args[1], ast.Constant):
            topic = c.args[1].value.replace('~', f'/{node_name}', 1)
            publishers[topic] = (types[c.args[0].id], getattr(c.args[2], 'id', None) == 'LATCHED')
    return node_name, publishers


def rviz_displays(displays):
    for d in displays:
        yield d
        yield from rviz_displays(d.get('Displays', []))      # rviz_common/Group


def test_rviz_config_shows_the_predictor_outputs_with_standard_plugins():
    rviz = yaml.safe_load(RVIZ_FILE.read_text())
    manager = rviz['Visualization Manager']
    displays = list(rviz_displays(manager['Displays']))
    assert {p['Class'] for p in rviz['Panels']} <= RVIZ_PANELS
    assert {d['Class'] for d in displays} <= set(RVIZ_DISPLAYS)
    assert {t['Class'] for t in manager['Tools']} <= RVIZ_TOOLS
    assert manager['Views']['Current']['Class'] in RVIZ_VIEWS
    assert manager['Transformation']['Current']['Class'] in RVIZ_TRANSFORMERS

    node_name, publishers = predictor_publishers()
    shown = {}
    for d in displays:
        if RVIZ_DISPLAYS[d['Class']] is None:
            assert 'Topic' not in d, d['Name']
            continue
        topic = d['Topic']
        assert topic['Value'] in publishers, f"{d['Name']}: {topic['Value']} is not published"
        msg_type, latched = publishers[topic['Value']]
        assert RVIZ_DISPLAYS[d['Class']] == msg_type, d['Name']
        # a transient-local subscription matches only a transient-local (latched) publisher
        assert topic['Durability Policy'] == ('Transient Local' if latched else 'Volatile')
        assert topic['Reliability Policy'] in ('Reliable', 'Best Effort')
        shown[topic['Value']] = d['Name']
    wanted = {f'/{node_name}/{t}' for t in ('path', 'poses', 'uncertainty', 'obstacle_markers')}
    assert wanted <= set(shown), wanted - set(shown)
    assert manager['Global Options']['Fixed Frame'] == \
        config('predictor.yaml')['predictor_node']['ros__parameters']['fixed_frame']


# -- dependencies ---------------------------------------------------------------------------------
def top_level_imports(path):
    """Top-level names of the absolute imports of a source file, lazy ones included."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split('.')[0])
    return names


def runtime_imports():
    """Third-party top-level modules the runtime sources import -> the files importing them."""
    found = {}
    for path in RUNTIME_SOURCES:
        for name in top_level_imports(path) - OWN_PACKAGES - set(sys.stdlib_module_names):
            found.setdefault(name, []).append(str(path.relative_to(REPO)))
    return found


def is_ros_package(module):
    """Tell a ROS package: installed from a ros-* wheel here (or one PyPI has no wheel of)."""
    dists = importlib.metadata.packages_distributions().get(module, [])
    return module in ROS_WITHOUT_WHEELS or any(d.startswith('ros-') for d in dists)


def package_xml(tag):
    return {e.text for e in ET.parse(REPO / 'package.xml').getroot().iter(tag)}


def test_package_xml_exec_depends_are_the_runtime_imports():
    imports = runtime_imports()
    assert {'rclpy', 'rcl_interfaces', 'rosgraph_msgs', 'numpy', 'launch_ros'} <= set(imports)
    unknown = {m: f for m, f in imports.items() if not is_ros_package(m) and m not in PIP_KEYS}
    assert not unknown, f'runtime imports without a rosdep key (add it to PIP_KEYS): {unknown}'
    keys = {PIP_KEYS[m][0] if m in PIP_KEYS else m for m in imports}
    exec_depends = package_xml('exec_depend')
    assert keys - exec_depends == set(), 'imported, not an exec_depend'
    assert exec_depends - keys == NOT_IMPORTED, 'an exec_depend nothing imports'


def test_plotting_and_scikit_learn_are_extras_not_runtime_requirements(setup_kwargs):
    imports = runtime_imports()
    assert not {'matplotlib', 'sklearn'} & set(imports)
    required = set(setup_kwargs['install_requires'])
    assert {dist for _, dist in PIP_KEYS.values()} <= required
    assert not {'matplotlib', 'scikit-learn'} & required
    extras = setup_kwargs['extras_require']
    assert 'matplotlib' in extras['plot'] and 'scikit-learn' in extras['evaluation']
    # the extras are what the side rooms import
    side = [*(REPO / 'tp_promp_ros' / 'evaluation').rglob('*.py'),
            *(REPO / 'tp_promp_ros' / 'examples').rglob('*.py')]
    assert {'matplotlib', 'sklearn'} <= set().union(*map(top_level_imports, side))
    assert {'python3-matplotlib', 'python3-sklearn'} <= package_xml('test_depend')
