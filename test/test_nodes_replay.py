"""bag_replay as a real process; the recorded object-pose bag replayed into predictor_node against the golden file."""

import json
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from msg_adapters.arrays import path_to_arrays, stamp_to_ns
from msg_adapters.bags import TYPESTORE
from tp_promp_ros.testing.client import Collector, spin_for, spin_until
from tp_promp_ros.testing.launch import NodeProcess, child_env
from tp_promp_ros.datasets.sample_bags import DEMO_BAGS, GRIPPER_TOPIC, OBJECT_BAG, OBJECT_TOPICS
from tp_promp_ros.nodes.training import TrainingConfig, train

#: Made by bench/make_sample_bags.py beside the sample bags.
REPLAY_GOLDEN = pathlib.Path(__file__).resolve().parent / 'data' / 'replay_golden.json'
REPLAY = ['-m', 'tp_promp_ros.nodes.bag_replay']


def bag_messages(topic):
    from rosbags.rosbag2 import Reader
    with Reader(OBJECT_BAG) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, TYPESTORE.deserialize_cdr(raw, c.msgtype)) for c, t, raw in reader.messages(connections=conns)]


def replay_until_done(node, args, timeout=20.0):
    proc = NodeProcess([*REPLAY, *args])
    try:
        spin_until(node, lambda: not proc.alive(), timeout, 'the replay to finish and exit')
        spin_for(node, 0.3)                        # the last messages' callbacks
        assert proc.stop() == 0 and proc.lines_matching('^DONE'), proc.output
    finally:
        proc.kill()
    return proc


@pytest.fixture(scope='module')
def golden():
    return json.loads(REPLAY_GOLDEN.read_text())


def test_replayed_object_poses_give_the_golden_paths(tmp_path, golden, launch, node):
    report = train(TrainingConfig(str(DEMO_BAGS), str(tmp_path / 'model.npz'), GRIPPER_TOPIC, OBJECT_TOPICS,
                                  **golden['training']))
    assert list(report.demos) == golden['demos'] and abs(report.model.duration - golden['duration_s']) < 1e-12
    settings = [a for k, v in golden['predictor'].items() for a in ('-p', f'{k}:={v}')]
    with launch(['-m', 'tp_promp_ros.nodes.predictor_node', '--ros-args', '-p', f'model_path:={tmp_path / "model.npz"}',
                 '-p', 'model_topic:=/replay_test/model', *settings]) as predictor:
        paths = Collector(node, Path, '/predictor_node/path')
        paths.wait_publisher()
        replay = replay_until_done(node, [str(OBJECT_BAG), '--rate', '4'])
        assert replay.lines_matching(r'^DONE 100 messages')
        assert predictor.alive() and not predictor.lines_matching('Traceback|WARN')
    expected = golden['paths']
    assert [stamp_to_ns(p.header.stamp) for p in paths.messages] == [g['start_ns'] for g in expected]
    for path, gold in zip(paths.messages, expected):
        stamps, positions, _ = path_to_arrays(path)
        assert stamps.tolist() == gold['stamps_ns']
        assert np.abs(positions - np.array(gold['positions'])).max() < 1e-6, gold['scene']


def test_replay_keeps_the_recorded_timing_scaled_by_rate_and_filters_topics(node):
    a = Collector(node, PoseStamped, '/object_a/pose')
    b = Collector(node, PoseStamped, '/object_b/pose')
    replay = replay_until_done(node, [str(OBJECT_BAG), '--rate', '3.0', '--topics', '/object_a/pose'])
    assert "topics=['/object_a/pose'] rate=3.0" in replay.lines_matching('^READY')[0]
    recorded = bag_messages('/object_a/pose')
    assert len(a.messages) == len(recorded) == 50 and b.messages == []
    for got, (_, want) in zip(a.messages, recorded):
        assert stamp_to_ns(got.header.stamp) == stamp_to_ns(want.header.stamp)
        assert (got.pose.position.x, got.pose.position.y) == (want.pose.position.x, want.pose.position.y)
    gaps = np.diff(a.arrivals)
    recorded_gaps = np.diff([t for t, _ in recorded]) / 1e9 / 3.0          # 0.033 s at rate 3
    assert abs(np.median(gaps) - np.median(recorded_gaps)) < 0.01
    assert abs((a.arrivals[-1] - a.arrivals[0]) - recorded_gaps.sum()) < 0.15


def test_replay_loops_until_interrupted(node):
    a = Collector(node, PoseStamped, '/object_a/pose')
    proc = NodeProcess([*REPLAY, str(OBJECT_BAG), '--rate', '10', '--loop', '--topics', '/object_a/pose'])
    try:
        spin_until(node, lambda: len(a.messages) > 60, 15.0, 'a second pass over the bag')
        assert proc.alive() and not proc.lines_matching('^DONE')
        assert proc.stop() == 0
    finally:
        proc.kill()


@pytest.mark.parametrize('args, message', [
    ([str(OBJECT_BAG), '--topics', '/nope'], r"error: topic\(s\) \['/nope'\] not in bag .* it has \['/object_a/pose', "
                                             r"'/object_b/pose'\]"),
    (['/no/such/bag'], r'error: cannot open bag /no/such/bag'),
    ([str(OBJECT_BAG), '--rate', '0'], r'--rate must be > 0, got 0.0'),
])
def test_replay_refuses_bad_arguments_with_a_reason(args, message):
    out = subprocess.run([sys.executable, *REPLAY, *args], capture_output=True, text=True, timeout=30, env=child_env())
    assert out.returncode == 2
    assert re.search(message, out.stderr), out.stderr
