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
The README's learner section.

Its parameter table is the node's declarations, its commands run as written.
"""

import os
from pathlib import Path
import re
import shutil
import sys

import pytest
from tp_promp_ros.core.model_file import load_model, save_model
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.sample_bags import DEMO_BAGS
from tp_promp_ros.testing.launch import NodeProcess
import yaml

REPO = Path(__file__).resolve().parents[1]
README = (REPO / 'README.md').read_text()
VENV_BIN = Path(sys.executable).parent


def parameter_table(title, header):
    """
    README rows of a node's parameter table.

    Name -> its cells after the name, stripped of backticks.
    """
    section = README[README.index(title):]
    rows = {}
    start = section.index(header)
    for line in section[start:].splitlines()[2:]:
        if not line.startswith('|'):
            break
        cells = [
            cell.strip().strip('`') for cell in line.strip('|').split('|', header.count('|') - 2)
        ]
        rows[cells[0]] = cells[1:]
    return rows


def learner_table():
    """README rows of the learner parameter table: name -> (default as YAML text, unit)."""
    rows = parameter_table(
        '### Training: `learner_node`', '| parameter | default | unit | meaning |'
    )
    return {name: (default, unit) for name, (default, unit, _) in rows.items()}


def declared_parameters(node):
    """Map name -> value of every parameter ``node`` declares beyond what every node has."""
    import rclpy

    bare = rclpy.create_node('bare_node')
    try:
        inherited = set(bare.list_parameters([], 0).names)
    finally:
        bare.destroy_node()
    return {
        n: node.get_parameter(n).value
        for n in node.list_parameters([], 0).names
        if n not in inherited
    }


def learner_commands():
    """Return the README's bash commands starting learner_node, as written."""
    return [
        c
        for c in re.findall(r'```bash\n(.*?)\n```', README, re.S)
        if c.startswith('learner_node ')
    ]


def test_parameter_table_lists_every_learner_parameter_with_its_default(ros):
    from tp_promp_ros.nodes.learner_node import LearnerNode
    from tp_promp_ros.nodes.parameters import LEARNER

    learner = LearnerNode()
    try:
        declared = declared_parameters(learner)
    finally:
        learner.destroy_node()
    table = learner_table()
    objects = declared['objects']
    assert {n for n in declared if not n.startswith('object_topics.')} | {
        'object_topics.<object>'
    } == set(table)
    for name, (default, unit) in table.items():
        assert unit, f'{name}: no unit column'
        if name == 'object_topics.<object>':
            assert default == '/<object>/pose'
            assert all(declared[f'object_topics.{o}'] == f'/{o}/pose' for o in objects)
        else:
            assert yaml.safe_load(default if default != "''" else '""') == declared[name], name
            assert unit == LEARNER[name].unit, name  # the unit of the parameter table in the code
    # the shipped parameter file holds the same values
    shipped = yaml.safe_load((REPO / 'config' / 'learner.yaml').read_text())['learner_node'][
        'ros__parameters'
    ]
    topics = shipped.pop('object_topics')
    assert shipped == {n: v for n, v in declared.items() if not n.startswith('object_topics.')}
    assert topics == {o: declared[f'object_topics.{o}'] for o in objects}


@pytest.mark.parametrize('command', learner_commands(), ids=['parameters', 'params-file'])
def test_learner_commands_work_as_written_from_another_directory(command, tmp_path):
    assert len(learner_commands()) == 2
    shutil.copytree(DEMO_BAGS, tmp_path / 'my_bags')
    env = {'PATH': f'{VENV_BIN}{os.pathsep}{os.environ["PATH"]}'}
    proc = NodeProcess(['-c', f'exec {command}'], executable='bash', env=env, cwd=tmp_path)
    try:
        ready = proc.wait_for('^READY', timeout=60)
    finally:
        proc.stop()
    n = len(list(DEMO_BAGS.iterdir()))
    assert re.search(rf'trained: trained on \d+ of {n} demos given', ready), proc.output
    model = load_model(tmp_path / 'my_model.npz', TPProMP)
    assert model.object_names == ('object_a', 'object_b')
    assert model.summary['demos_given'] == n


def test_predictor_parameter_table_is_the_declarations_and_the_parameter_table(ros, tmp_path):
    from tp_promp_ros.nodes.parameters import PREDICTOR
    from tp_promp_ros.nodes.predictor_node import PredictorNode

    predictor = PredictorNode()  # no model_path: declares everything but pose_topics.<object>
    try:
        declared = declared_parameters(predictor)
        described = {d.name: d for d in predictor.describe_parameters(list(declared))}
    finally:
        predictor.destroy_node()
    table = parameter_table(
        '### Prediction: `predictor_node`',
        '| parameter | default | unit | range | live | meaning |',
    )
    assert set(declared) | {'pose_topics.<object>'} == set(table)
    for name, (default, unit, allowed, live, _) in table.items():
        if name == 'pose_topics.<object>':
            assert (default, live) == ('/<object>/pose', 'no')
            continue
        spec = PREDICTOR[name]
        assert yaml.safe_load(default if default != "''" else '""') == declared[name], name
        assert unit == spec.unit and live == ('no' if spec.read_only else 'yes'), name
        assert described[name].read_only == spec.read_only, name
        if spec.choices:
            assert allowed == 'one of ' + ', '.join(spec.choices), name
        elif spec.low is not None or spec.high is not None:
            assert allowed and allowed in spec.range_text(), name
            assert described[name].floating_point_range or described[name].integer_range, name
        else:
            assert allowed == '-', name
    # the shipped parameter file sets every parameter, to the defaults but for the model file
    shipped = yaml.safe_load((REPO / 'config' / 'predictor.yaml').read_text())['predictor_node'][
        'ros__parameters'
    ]
    topics = shipped.pop('pose_topics')
    assert shipped.pop('model_path') == 'tp_promp_model.npz'
    assert shipped == {n: v for n, v in declared.items() if n != 'model_path'}
    assert topics == {o: f'/{o}/pose' for o in ('object_a', 'object_b')}


def condition_snippet():
    """Return the README's ~/condition client (the predictor section's Python block)."""
    section = README[README.index('### Prediction: `predictor_node`'):]
    return re.findall(r'```python\n(.*?)\n```', section, re.S)[0]


def test_the_condition_client_works_as_written(launch, node, tmp_path):
    from test_nodes_predictor import fit, Rig, scene
    save_model(fit(31), tmp_path / 'model.npz')
    args = ['-m', 'tp_promp_ros.nodes.predictor_node', '--ros-args', '-p',
            f'model_path:={tmp_path / "model.npz"}', '-p', 'model_topic:=/readme_test/model',
            '-p', 'pose_timeout:=60.0']
    with launch(args) as predictor:
        rig = Rig(node).match_poses()
        rig.path_stamped(rig.publish(scene(3)))
        client = NodeProcess(['-c', condition_snippet()])
        try:
            line = client.wait_for(r'^\d+ poses$', timeout=30)
        finally:
            client.stop()
        assert line == '100 poses', client.output
        predictor.wait_for(r'~/condition: plan of 100 poses through 1 via-point\(s\)')


def replay_command():
    """Return the README's bag_replay command (the replay section's first bash block)."""
    section = README[README.index('### Replaying a bag (`bag_replay`)'):]
    return re.findall(r'```bash\n(.*?)\n```', section, re.S)[0]


def test_the_condition_client_works_after_the_readme_replay_played_once(launch, node, tmp_path):
    from test_nodes_predictor import fit
    from tp_promp_ros.testing.client import Collector, latched_reader, spin_for
    from nav_msgs.msg import Path as PathMsg

    save_model(fit(31), tmp_path / 'model.npz')  # objects object_a and object_b, as the bags
    args = ['-m', 'tp_promp_ros.nodes.predictor_node', '--ros-args', '-p',
            f'model_path:={tmp_path / "model.npz"}', '-p', 'model_topic:=/readme_replay/model']
    # as the README starts it: on the wall clock, where poses age after the replay ends
    env = {'PATH': f'{VENV_BIN}{os.pathsep}{os.environ["PATH"]}'}
    with launch(args) as predictor:
        paths = Collector(node, PathMsg, '/predictor_node/path', latched_reader())
        replay = NodeProcess(['-c', f'exec {replay_command()}'], executable='bash', env=env,
                             cwd=REPO)
        try:
            paths.wait(1, timeout=30)
            # one pass of the 4.9 s bag at --rate 2, then the poses' pose_timeout (1 s): the
            # newcomer's client comes later than that
            spin_for(node, 2.45 + 1.0 + 0.5)
            client = NodeProcess(['-c', condition_snippet()])
            try:
                line = client.wait_for(r'^\d+ poses$', timeout=30)
            finally:
                client.stop()
        finally:
            replay.stop()
        assert line == '100 poses', predictor.output
