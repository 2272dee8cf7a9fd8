"""The README's learner section: its parameter table is the node's declarations, its commands run as written."""

import os
import re
import shutil
import sys
from pathlib import Path

import pytest
import yaml

from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.sample_bags import DEMO_BAGS
from tp_promp_ros.testing.launch import NodeProcess

REPO = Path(__file__).resolve().parents[1]
README = (REPO / 'README.md').read_text()
VENV_BIN = Path(sys.executable).parent


def learner_table():
    """README rows of the learner parameter table: name -> (default as YAML text, unit)."""
    section = README[README.index('### Training: `learner_node`'):]
    header = section.index('| parameter | default | unit | meaning |')
    rows = {}
    for line in section[header:].splitlines()[2:]:
        if not line.startswith('|'):
            break
        name, default, unit, _ = (cell.strip().strip('`') for cell in line.strip('|').split('|', 3))
        rows[name] = (default, unit)
    return rows


def learner_commands():
    """The README's bash commands starting learner_node, as written."""
    return [c for c in re.findall(r'```bash\n(.*?)\n```', README, re.S) if c.startswith('learner_node ')]


def test_parameter_table_lists_every_learner_parameter_with_its_default(ros):
    from tp_promp_ros.nodes.learner_node import LearnerNode
    bare = ros.create_node('bare_node')
    learner = LearnerNode()
    try:
        inherited = set(bare.list_parameters([], 0).names)
        declared = {n: learner.get_parameter(n).value for n in learner.list_parameters([], 0).names
                    if n not in inherited}
    finally:
        learner.destroy_node()
        bare.destroy_node()
    table = learner_table()
    objects = declared['objects']
    assert {n for n in declared if not n.startswith('object_topics.')} | {'object_topics.<object>'} == set(table)
    for name, (default, unit) in table.items():
        assert unit, f'{name}: no unit column'
        if name == 'object_topics.<object>':
            assert default == '/<object>/pose'
            assert all(declared[f'object_topics.{o}'] == f'/{o}/pose' for o in objects)
        else:
            assert yaml.safe_load(default if default != "''" else '""') == declared[name], name
    # the shipped parameter file holds the same values
    shipped = yaml.safe_load((REPO / 'config' / 'learner.yaml').read_text())['learner_node']['ros__parameters']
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
    model = TPProMP.load(tmp_path / 'my_model.npz')
    assert model.object_names == ('object_a', 'object_b')
    assert model.summary['demos_given'] == n
