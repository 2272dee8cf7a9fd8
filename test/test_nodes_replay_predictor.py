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
The recorded object-pose bag replayed by bag_replay into predictor_node.

Against the golden file, and with use_sim_time.
"""

import json
import pathlib

from msg_adapters.arrays import path_to_arrays, stamp_to_ns
from nav_msgs.msg import Path
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters
from test_nodes_replay import bag_messages, predictor_command, replay_until_done
from tp_promp_ros.datasets.sample_bags import DEMO_BAGS, GRIPPER_TOPIC, OBJECT_BAG, OBJECT_TOPICS
from tp_promp_ros.nodes.training import train, TrainingConfig
from tp_promp_ros.testing.client import call, Collector, latched_reader, spin_for

#: Made by bench/make_sample_bags.py beside the sample bags.
REPLAY_GOLDEN = pathlib.Path(__file__).resolve().parent / 'data' / 'replay_golden.json'


@pytest.fixture(scope='module')
def golden():
    return json.loads(REPLAY_GOLDEN.read_text())


@pytest.fixture(scope='module')
def golden_model(golden, tmp_path_factory):
    """Return the training report of the sample demo bags with the golden file's settings."""
    return train(
        TrainingConfig(
            str(DEMO_BAGS),
            str(tmp_path_factory.mktemp('golden') / 'model.npz'),
            GRIPPER_TOPIC,
            OBJECT_TOPICS,
            calibrate_observation=False,  # the golden paths are the scenes' alone
            **golden['training'],
        )
    )


def test_replayed_object_poses_give_the_golden_paths(golden, golden_model, launch, node):
    report = golden_model
    assert (
        list(report.demos) == golden['demos']
        and abs(report.model.duration - golden['duration_s']) < 1e-12
    )
    settings = [a for k, v in golden['predictor'].items() for a in ('-p', f'{k}:={v}')]
    with launch(
        # 100 messages at --rate 4 arrive at ~80 msg/s: a history of 10 per pose topic could lose
        # the first scene's poses to the next ones while a loaded predictor is still starting;
        # max_rate's 20 ms would let a held-back change wait for a later tick's pose
        predictor_command(report.model_path, '/replay_test/model', *settings,
                          '-p', 'pose_qos_depth:=200', '-p', 'max_rate:=1000.0')
    ) as predictor:
        paths = Collector(node, Path, '/predictor_node/path', latched_reader())
        paths.wait_publisher()
        # an answered service call: the predictor spins, so the replay meets no startup backlog
        call(node, GetParameters, '/predictor_node/get_parameters',
             GetParameters.Request(names=['n_points']))
        replay = replay_until_done(node, [str(OBJECT_BAG), '--rate', '4'])
        assert replay.lines_matching(r'^DONE 100 messages')
        assert predictor.alive() and not predictor.lines_matching('Traceback|WARN')
    expected = golden['paths']
    assert len(paths.messages) == len(expected), [p.header.stamp for p in paths.messages]
    starts = [g['start_ns'] for g in expected]
    for path, gold, end in zip(paths.messages, expected, [*starts[1:], starts[-1] + 10**9]):
        stamps, positions, _ = path_to_arrays(path)
        # A path starts at its newest pose's stamp: the scene's first tick, or a tick later
        # when the executor took one object's next pose first (rclpy does not order topics)
        start = stamp_to_ns(path.header.stamp)
        assert gold['start_ns'] <= start < end, gold['scene']
        assert [t - start for t in stamps.tolist()] == [
            t - gold['start_ns'] for t in gold['stamps_ns']
        ]
        assert np.abs(positions - np.array(gold['positions'])).max() < 1e-6, gold['scene']


def test_with_use_sim_time_the_predictor_judges_staleness_by_the_replayed_clock(
    golden_model, launch, node
):
    """
    Two predictors hear the same replay; when it ends the replayed clock stops.

    Two wall seconds later (pose_timeout 1 s) the use_sim_time predictor still
    holds its poses current (ROS time has not moved since the last one) and
    plans; the wall-clock one calls them stale.
    """
    from nav_msgs.srv import GetPlan

    base = predictor_command(golden_model.model_path, '/sim_time_test/model',
                             '-p', 'pose_timeout:=1.0')
    with launch([*base, '-r', '__node:=sim_predictor', '-p', 'use_sim_time:=true']) as sim, launch(
        [*base, '-r', '__node:=wall_predictor']
    ) as wall:
        paths = Collector(node, Path, '/sim_predictor/path', latched_reader())
        paths.wait_publisher()
        awaited = ','.join(f'{t}:2' for t in OBJECT_TOPICS.values())
        replay = replay_until_done(
            node, [str(OBJECT_BAG), '--rate', '4', '--clock', '--wait-for', f'{awaited},/clock']
        )
        last_stamp = max(
            stamp_to_ns(m.header.stamp) for t in OBJECT_TOPICS.values() for _, m in bag_messages(t)
        )
        spin_for(node, 2.0)
        plans = {
            name: call(node, GetPlan, f'/{name}/condition', GetPlan.Request()).plan
            for name in ('sim_predictor', 'wall_predictor')
        }
        assert len(plans['sim_predictor'].poses) == 100, sim.output  # n_points' default
        assert stamp_to_ns(plans['sim_predictor'].header.stamp) == last_stamp
        assert plans['wall_predictor'].poses == []
        wall.wait_for(
            r'~/condition failed, returning an empty plan: stale pose \(object_\w \d+\.\d+ s old'
        )
        assert not sim.lines_matching('stale'), sim.output
        assert paths.messages  # it streamed during the replay too
        assert replay.lines_matching(r'^DONE 100 messages')
