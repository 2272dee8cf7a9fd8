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
bag_replay as a real process: timing, topics, loop, QoS, /clock, the start gate.

The replays into predictor_node are test_nodes_replay_predictor.py's.
"""

import os
import re
import signal
import sqlite3
import subprocess
import sys
import time

from geometry_msgs.msg import PoseStamped
from msg_adapters.arrays import stamp_to_ns
from msg_adapters.bags import POSE_STAMPED, pose_stamped, START_NS, TYPESTORE, write_bag
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from rosgraph_msgs.msg import Clock
from tp_promp_ros.datasets.sample_bags import OBJECT_BAG
from tp_promp_ros.nodes.bag_replay import parse_args, recorded_qos
from tp_promp_ros.testing.client import Collector, spin_for, spin_until
from tp_promp_ros.testing.launch import child_env, NodeProcess

REPLAY = ['-m', 'tp_promp_ros.nodes.bag_replay']


def bag_messages(topic):
    from rosbags.rosbag2 import Reader

    with Reader(OBJECT_BAG) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [
            (t, TYPESTORE.deserialize_cdr(raw, c.msgtype))
            for c, t, raw in reader.messages(connections=conns)
        ]


#: rosbag2's infinite duration, as `ros2 bag record` writes it into offered_qos_profiles.
INFINITE = QosTime(9223372036, 854775807)


def recorded(reliability, durability):
    """Return an offered QoS profile as rosbag2 records it (keep-last 10, default deadline ...)."""
    return Qos(
        QosHistory.KEEP_LAST,
        10,
        QosReliability[reliability],
        QosDurability[durability],
        INFINITE,
        INFINITE,
        QosLiveliness.AUTOMATIC,
        INFINITE,
        False,
    )


def pose_bag(path, times_s, topics, qos=None, storage='mcap'):
    """Write PoseStamped on ``topics`` at bag times START_NS + ``times_s`` (stamp = bag time)."""
    stamps = [START_NS + round(t * 1e9) for t in times_s]
    write_bag(
        path,
        [
            (topic, POSE_STAMPED, t, pose_stamped(t, 'world', (i, 0, 0), (0, 0, 0, 1)))
            for topic in topics
            for i, t in enumerate(stamps)
        ],
        qos=qos,
        storage=storage,
    )
    return stamps


def finish(node, proc, timeout=20.0):
    """Spin until the replay process exits by itself; its exit status."""
    try:
        spin_until(node, lambda: not proc.alive(), timeout, 'the replay to finish and exit')
        spin_for(node, 0.3)  # the last messages' callbacks
        return proc.stop()
    finally:
        proc.kill()


def replay_until_done(node, args, timeout=20.0):
    proc = NodeProcess([*REPLAY, *args])
    assert finish(node, proc, timeout) == 0 and proc.lines_matching('^DONE'), proc.output
    return proc


def predictor_command(model, model_topic, *extra):
    """Return the arguments starting predictor_node on ``model``, announced on ``model_topic``."""
    return ['-m', 'tp_promp_ros.nodes.predictor_node', '--ros-args', '-p', f'model_path:={model}',
            '-p', f'model_topic:={model_topic}', *extra]


def test_replay_keeps_the_recorded_timing_scaled_by_rate_and_filters_topics(node):
    a = Collector(node, PoseStamped, '/object_a/pose')
    b = Collector(node, PoseStamped, '/object_b/pose')
    replay = replay_until_done(
        node, [str(OBJECT_BAG), '--rate', '3.0', '--topics', '/object_a/pose']
    )
    assert "topics=['/object_a/pose'] rate=3.0" in replay.lines_matching('^READY')[0]
    recorded = bag_messages('/object_a/pose')
    assert len(a.messages) == len(recorded) == 50 and b.messages == []
    for got, (_, want) in zip(a.messages, recorded):
        assert stamp_to_ns(got.header.stamp) == stamp_to_ns(want.header.stamp)
        assert (got.pose.position.x, got.pose.position.y) == (
            want.pose.position.x,
            want.pose.position.y,
        )
    gaps = np.diff(a.arrivals)
    recorded_gaps = np.diff([t for t, _ in recorded]) / 1e9 / 3.0  # 0.033 s at rate 3
    assert abs(np.median(gaps) - np.median(recorded_gaps)) < 0.01
    assert abs((a.arrivals[-1] - a.arrivals[0]) - recorded_gaps.sum()) < 0.15


def test_replay_loops_until_interrupted(node):
    a = Collector(node, PoseStamped, '/object_a/pose')
    proc = NodeProcess(
        [*REPLAY, str(OBJECT_BAG), '--rate', '10', '--loop', '--topics', '/object_a/pose']
    )
    try:
        spin_until(node, lambda: len(a.messages) > 60, 15.0, 'a second pass over the bag')
        assert proc.alive() and not proc.lines_matching('^DONE')
        assert proc.stop() == 0
    finally:
        proc.kill()


def run_replay(args, timeout=30):
    """Run bag_replay to its end (``timeout`` bounds a hang); the finished process."""
    return subprocess.run(
        [sys.executable, *REPLAY, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=child_env(),
    )


@pytest.mark.parametrize(
    'args, message',
    [
        (
            [str(OBJECT_BAG), '--topics', '/nope'],
            r"error: topic\(s\) \['/nope'\] not in bag .* it has \['/object_a/pose', "
            r"'/object_b/pose'\]",
        ),
        (['/no/such/bag'], r'error: cannot open bag /no/such/bag'),
        # a pybind TypeError from rclpy's int32 depth before
        (
            [str(OBJECT_BAG), '--qos-depth', '2147483648'],
            r"argument --qos-depth: expected a number in \[1, 100000\], got '2147483648'",
        ),
        # a /clock grid of 1 ns steps before: a hang
        (
            [str(OBJECT_BAG), '--clock', 'inf'],
            r"argument --clock: expected a number in \[0.1, 1000\], got 'inf'",
        ),
        (
            [str(OBJECT_BAG), '--rate', 'inf'],
            r"argument --rate: expected a number in \[0.001, 1000\], got 'inf'",
        ),
        (
            [str(OBJECT_BAG), '--wait-for', '/object_a/pose', '--wait-subscribers', '0'],
            r'--wait-for needs a deadline: --wait-subscribers > 0, got 0.0',
        ),
        (
            [str(OBJECT_BAG), '--wait-for', '/clock'],
            r"--wait-for topic\(s\) \['/clock'\] not replayed; "
            r"replayed: \['/object_a/pose', '/object_b/pose'\]",
        ),
        (  # was a traceback and status 1
            [str(OBJECT_BAG), '--ros-args', '--params-file', '/no/such/params.yaml'],
            r"error: bad ROS arguments: Failed to parse ROS arguments: Couldn't parse params "
            r"file: '--params-file /no/such/params.yaml'. Error: Error opening YAML file\n",
        ),
    ],
)
def test_replay_refuses_bad_arguments_with_a_reason(args, message):
    out = run_replay(args)
    assert out.returncode == 2 and 'Traceback' not in out.stderr, out.stderr
    assert re.search(message, out.stderr), out.stderr


@pytest.mark.parametrize(
    'option, value',
    [
        ('--rate', '0'),
        ('--rate', '-1'),
        ('--rate', 'nan'),
        ('--rate', '1e308'),  # its /clock step overflowed int before
        ('--clock', '0'),
        ('--clock', '-1'),
        ('--clock', 'nan'),
        ('--clock', '1e9'),
        ('--subscribers', '0'),
        ('--subscribers', '1001'),
        ('--wait-subscribers', '-1'),
        ('--wait-subscribers', 'nan'),  # started at once, "after nan s", before
        ('--wait-subscribers', 'inf'),
        ('--qos-depth', '0'),
        ('--qos-depth', '1.5'),
        ('--wait-for', '/a:0'),
        ('--wait-for', '/a:1001'),
        ('--wait-for', '/a:\u0663'),  # int() reads an Arabic-Indic 3
        ('--wait-for', '/a,'),
    ],
)
def test_every_numeric_argument_is_range_checked_at_parse_time(option, value, capsys):
    with pytest.raises(SystemExit) as exit_:
        parse_args(['bag', option, value])
    assert exit_.value.code == 2
    assert re.search(f'argument {option}: expected .*got ', capsys.readouterr().err)


def test_numeric_arguments_accept_their_range_ends():
    lows = parse_args(
        ['bag', '--rate', '0.001', '--clock', '0.1', '--subscribers', '1', '--wait-subscribers',
         '0', '--qos-depth', '1']
    )
    highs = parse_args(
        ['bag', '--rate', '1000', '--clock', '1000', '--subscribers', '1000',
         '--wait-subscribers', '3600', '--qos-depth', '100000', '--wait-for', '/a:1000,/b']
    )
    assert (lows.rate, lows.clock, lows.subscribers, lows.wait_subscribers, lows.qos_depth) == (
        0.001, 0.1, 1, 0.0, 1
    )
    assert (highs.rate, highs.clock, highs.subscribers, highs.wait_subscribers) == (
        1000.0, 1000.0, 1000, 3600.0
    )
    assert (highs.qos_depth, highs.wait_for) == (100_000, {'/a': 1000, '/b': None})
    assert parse_args(['bag', '--clock']).clock == 40.0


def hundred_poses(path, storage='mcap'):
    """Write 100 PoseStamped on /a/pose, 10 ms apart, x = 0..99; the bag's data file."""
    pose_bag(path, [i / 100 for i in range(100)], ['/a/pose'], storage=storage)
    return next(path.glob('*.mcap' if storage == 'mcap' else '*.db3'))


def message_record(data, i):
    """Offset of pose i's mcap Message record: opcode, length (u64), then 30 header bytes."""
    t = START_NS + i * 10_000_000
    raw = bytes(TYPESTORE.serialize_cdr(pose_stamped(t, 'world', (i, 0, 0), (0, 0, 0, 1)),
                                        POSE_STAMPED))
    at = data.index(raw) - 31
    assert data[at] == 0x05, 'not a Message record'
    return at


def patched(file, edit):
    """Rewrite ``file`` with ``edit(bytearray of its bytes)`` applied."""
    data = bytearray(file.read_bytes())
    edit(data)
    file.write_bytes(bytes(data))


def set_record_length(length):
    def edit(data):
        at = message_record(data, 0)
        data[at + 1:at + 9] = length.to_bytes(8, 'little')
    return edit


def unknown_opcodes_from(first):
    """Make the Message records of poses ``first``..99 unknown records (skipped by the reader)."""
    def edit(data):
        for i in range(first, 100):
            data[message_record(data, i)] = 0x7F
    return edit


def damage(kind, bag):
    """Write the bag ``kind`` names at ``bag``: damaged, empty or otherwise unreplayable."""
    if kind == 'garbage metadata.yaml':
        hundred_poses(bag, 'sqlite3')
        (bag / 'metadata.yaml').write_bytes(b'\xff\xfe rosbag2_bagfile_information: [\n')
    elif kind.startswith('truncated'):
        data = hundred_poses(bag, kind.split()[1])
        os.truncate(data, data.stat().st_size // 2)
    elif kind == 'mcap record length past the chunk':
        patched(hundred_poses(bag), set_record_length(10**6))
    elif kind == 'mcap record length 2**63':
        patched(hundred_poses(bag), set_record_length(2**63))
    elif kind == 'mcap records 49.. unreadable':
        patched(hundred_poses(bag), unknown_opcodes_from(49))
    elif kind == 'sqlite3 timestamp decades off':
        with sqlite3.connect(hundred_poses(bag, 'sqlite3')) as db:   # pose 50 at +36 years
            db.execute('UPDATE messages SET timestamp = timestamp + (1 << 60) WHERE id = 51')
    elif kind == 'no messages':
        with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            writer.add_connection('/a/pose', POSE_STAMPED, typestore=TYPESTORE)
    else:
        raise ValueError(kind)


@pytest.mark.parametrize(
    'kind, lines',
    [
        # each raised out of bag_replay with a traceback before (the last two: silent, or a hang)
        (
            'garbage metadata.yaml',
            [r"^error: cannot open bag \S+: UnicodeDecodeError: 'utf-8' codec can't decode"],
        ),
        (
            'truncated sqlite3',
            [r'^error: cannot open bag \S+: ReaderError: Cannot open database .*malformed'],
        ),
        ('truncated mcap', [r'^error: cannot open bag \S+: ReaderError: File end magic']),
        (
            'mcap record length past the chunk',
            [
                r'\[WARN\] .* 100 of the 100 messages on the replayed topics could not be read '
                r'from bag \S+ \(ReaderError: Truncated record at offset \d+: expected 1000000 '
                r'bytes, got \d+\.\); replay stopped$',
                r'^DONE 0 messages, 100 unreadable$',
            ],
        ),
        (
            'mcap record length 2**63',
            [
                r"\(OverflowError: cannot fit 'int' into an index-sized integer\); "
                r'replay stopped$',
                r'^DONE 0 messages, 100 unreadable$',
            ],
        ),
        (
            # read as 49 messages and DONE 49, status 0 before
            'mcap records 49.. unreadable',
            [
                r'\[WARN\] .* 51 of the 100 messages on the replayed topics could not be read '
                r'from bag \S+ \(it ended early\); replay stopped$',
                r'^DONE 49 messages, 51 unreadable$',
            ],
        ),
        (
            # waited for that message for 36 years before
            'sqlite3 timestamp decades off',
            [
                r'\[WARN\] .* 1 of the 100 messages on the replayed topics could not be read '
                r'from bag \S+ \(1 stamped outside the span the bag lists, '
                r'\[1700000000000000000, 1700000000990000001\) ns\); replay stopped$',
                r'^DONE 99 messages, 1 unreadable$',
            ],
        ),
        # --loop over it spun forever before
        ('no messages', [r'^error: nothing to replay from bag \S+: it lists no messages on '
                         r"\['/a/pose'\]$"]),
    ],
)
def test_damaged_or_empty_bags_exit_2_with_a_reason_never_a_traceback(tmp_path, kind, lines):
    damage(kind, tmp_path / 'bag')
    # --loop: a pass that lost messages must end the replay all the same
    out = run_replay([str(tmp_path / 'bag'), '--rate', '100', '--loop', '--wait-subscribers', '0'])
    assert out.returncode == 2 and 'Traceback' not in out.stderr, out.stdout + out.stderr
    for line in lines:
        assert re.search(line, out.stdout + out.stderr, re.MULTILINE), out.stdout + out.stderr


def test_a_damaged_mcap_replays_what_it_can_read_then_exits_2(tmp_path, node):
    damage('mcap records 49.. unreadable', tmp_path / 'bag')
    poses = Collector(node, PoseStamped, '/a/pose', qos=100)   # all 49 in ~50 ms: keep them
    proc = NodeProcess([*REPLAY, str(tmp_path / 'bag'), '--rate', '10', '--wait-for', '/a/pose'])
    assert finish(node, proc) == 2, proc.output
    assert [m.pose.position.x for m in poses.messages] == [float(i) for i in range(49)]
    assert proc.lines_matching('^DONE 49 messages, 51 unreadable$'), proc.output


def test_topics_that_cannot_be_published_are_skipped_with_a_warning(tmp_path):
    """A type whose package is not installed, a name no ROS topic can have; the rest plays."""
    typestore = get_typestore(Stores.ROS2_KILTED)
    typestore.register(get_types_from_msg('int32 x', 'foo_msgs/msg/Bar'))
    evil = '/evil\n[ERROR] [0.0] [bag_replay]: forged'
    bag = tmp_path / 'bag'
    with Writer(bag, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        bar = writer.add_connection('/foo/bar', 'foo_msgs/msg/Bar', typestore=typestore)
        forged = writer.add_connection(evil, POSE_STAMPED, typestore=typestore)
        poses = writer.add_connection('/a/pose', POSE_STAMPED, typestore=typestore)
        for i in range(5):
            t = START_NS + i * 10_000_000
            pose = bytes(TYPESTORE.serialize_cdr(pose_stamped(t, 'world', (i, 0, 0), (0, 0, 0, 1)),
                                                 POSE_STAMPED))
            writer.write(bar, t, bytes(typestore.serialize_cdr(
                typestore.types['foo_msgs/msg/Bar'](x=i), 'foo_msgs/msg/Bar')))
            writer.write(forged, t, pose)
            writer.write(poses, t, pose)
    out = run_replay([str(bag), '--rate', '100', '--wait-subscribers', '0'])
    assert out.returncode == 0 and 'Traceback' not in out.stderr, out.stderr
    assert re.search(r'^DONE 5 messages$', out.stdout, re.MULTILINE), out.stdout
    assert "topics=['/a/pose']" in out.stdout
    assert re.search(
        r'\[WARN\] .* skipping /foo/bar \(foo_msgs/msg/Bar\): message type not installed '
        r"\(ModuleNotFoundError: No module named 'foo_msgs'\)$",
        out.stderr,
        re.MULTILINE,
    ), out.stderr
    # the topic's newline is escaped: one WARN line, no forged ERROR line
    assert re.search(
        r'\[WARN\] .* skipping ' + re.escape(r'/evil\n[ERROR] [0.0] [bag_replay]: forged') +
        r' \(geometry_msgs/msg/PoseStamped\): Invalid topic name: ',
        out.stderr,
    ), out.stderr
    assert not re.search('^\\[ERROR\\]', out.stderr, re.MULTILINE), out.stderr
    out = run_replay([str(bag), '--topics', '/foo/bar'])
    assert out.returncode == 2 and 'Traceback' not in out.stderr, out.stderr
    listed = re.escape(str(sorted(['/a/pose', evil, '/foo/bar'])))   # a repr: escaped
    assert re.search(r'^error: nothing to replay from bag \S+: no publishable topic among ' +
                     listed + '$', out.stderr, re.MULTILINE), out.stderr


@pytest.mark.parametrize('signals', [(signal.SIGTERM,), (signal.SIGINT, signal.SIGINT),
                                     (signal.SIGTERM, signal.SIGTERM)])
def test_sigterm_ends_a_replay_waiting_for_its_next_message_with_status_0(tmp_path, signals):
    """One signal or two 1 ms apart (timeout(1) forwarding one): status 0, no traceback."""
    pose_bag(tmp_path / 'bag', [0.0, 60.0], ['/a/pose'])
    proc = NodeProcess([*REPLAY, str(tmp_path / 'bag'), '--wait-subscribers', '0'])
    try:
        proc.wait_for('^READY', 15.0)
        time.sleep(0.3)   # into the 60 s wait for the second message
        for sig in signals:  # the second in the first one's cleanup
            os.killpg(proc.proc.pid, sig)
            time.sleep(0.001)
        assert proc.proc.wait(timeout=5) == 0, proc.output   # ran on to the end before
        assert not proc.lines_matching('Traceback|^DONE'), proc.output
    finally:
        proc.kill()


def test_a_fifo_or_device_is_refused_not_waited_on(tmp_path):
    """Opening a FIFO blocks until a writer comes: refused (status 2) as no regular file."""
    os.mkfifo(tmp_path / 'demo.mcap')
    folder = tmp_path / 'bag'
    pose_bag(folder, [0.0, 0.1], ['/a/pose'])
    os.mkfifo(folder / 'extra.db3')  # a FIFO among a folder bag's files
    for path in (tmp_path / 'demo.mcap', folder, '/dev/null'):
        out = run_replay([str(path)], timeout=30)
        assert out.returncode == 2 and 'Traceback' not in out.stderr, out.stderr
        assert re.search(r'^error: cannot open bag \S+: \S+ is not a regular file$', out.stderr,
                         re.MULTILINE), out.stderr


def test_a_reader_gone_from_stdout_stops_no_replay(tmp_path):
    """A stdout whose pipe is closed (bag_replay ... | head -1): the replay runs on, status 0."""
    pose_bag(tmp_path / 'bag', [0.0, 0.1], ['/a/pose'])
    proc = subprocess.Popen([sys.executable, *REPLAY, str(tmp_path / 'bag'), '--wait-subscribers',
                             '0'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=child_env())
    proc.stdout.close()  # READY and DONE meet a broken pipe
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0 and 'Traceback' not in err and 'Exception' not in err, err


# rclpy's own incompatible-QoS handler (for be_reliable below) logs through a deprecated call
@pytest.mark.filterwarnings('ignore:Deprecated in favor of:DeprecationWarning')
def test_recorded_qos_is_offered_and_without_one_reliable_volatile(tmp_path, node):
    bag = tmp_path / 'qos_bag'
    pose_bag(
        bag,
        [0.0, 0.1, 0.2, 0.3, 0.4],
        ['/be/pose', '/latched/pose', '/plain/pose'],
        qos={
            '/be/pose': [recorded('BEST_EFFORT', 'VOLATILE')],
            '/latched/pose': [recorded('RELIABLE', 'TRANSIENT_LOCAL')],
        },
    )
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    be = Collector(node, PoseStamped, '/be/pose', best_effort)
    be_reliable = Collector(node, PoseStamped, '/be/pose')  # incompatible: gets nothing
    plain = Collector(node, PoseStamped, '/plain/pose')
    # held until /latched/pose is subscribed, so the offered profiles can be read first
    proc = NodeProcess(
        [*REPLAY, str(bag), '--wait-for', '/latched/pose', '--wait-subscribers', '30']
    )
    try:
        offered = {}
        for topic in ('/be/pose', '/latched/pose', '/plain/pose'):
            spin_until(
                node,
                lambda: node.get_publishers_info_by_topic(topic),
                10.0,
                f'the replay publisher of {topic}',
            )
            (info,) = node.get_publishers_info_by_topic(topic)
            offered[topic] = (info.qos_profile.reliability, info.qos_profile.durability)
        assert offered == {
            '/be/pose': (ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE),
            '/latched/pose': (ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL),
            '/plain/pose': (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE),
        }
        assert not proc.lines_matching('^READY')
        latched = Collector(
            node,
            PoseStamped,
            '/latched/pose',
            QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL),
        )
        assert finish(node, proc) == 0, proc.output
    finally:
        proc.kill()
    assert [m.pose.position.x for m in be.messages] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert len(latched.messages) == len(plain.messages) == 5 and be_reliable.messages == []
    for line in (
        '/be/pose: offering the recorded QoS, best_effort + volatile',
        '/latched/pose: offering the recorded QoS, reliable + transient_local',
        '/plain/pose: no QoS profile recorded; offering reliable + volatile',
    ):
        assert proc.lines_matching(re.escape(line)), proc.output


def test_recorded_qos_falls_back_on_disagreeing_or_unknown_profiles():
    be, rel = recorded('BEST_EFFORT', 'VOLATILE'), recorded('RELIABLE', 'VOLATILE')
    # history differs between the two: it is local to a publisher, the rest agrees
    qos, reason = recorded_qos([be, be._replace(depth=1, history=QosHistory.KEEP_ALL)], depth=7)
    assert reason is None
    assert (qos.reliability, qos.durability, qos.depth) == (
        ReliabilityPolicy.BEST_EFFORT,
        DurabilityPolicy.VOLATILE,
        7,
    )
    assert qos.deadline.nanoseconds == 2**63 - 1  # rosbag2's infinite, kept
    assert recorded_qos([be, rel], depth=7) == (
        None,
        '2 recorded publishers offered different QoS profiles',
    )
    assert recorded_qos([rel._replace(durability=QosDurability.UNKNOWN)], 7) == (
        None,
        'recorded durability UNKNOWN cannot be offered',
    )
    assert recorded_qos([], 7) == (None, 'no QoS profile recorded')
    # an OverflowError out of rclpy's Duration before
    assert recorded_qos([rel._replace(deadline=QosTime(2**62, 0))], 7) == (
        None,
        'recorded deadline or liveliness lease out of range',
    )


def test_clock_publishes_the_bag_time_on_a_grid_and_at_every_message(tmp_path, ros):
    times = [0.0, 0.3, 0.35, 0.9, 1.0, 1.5]
    stamps = pose_bag(tmp_path / 'clock_bag', times, ['/object_a/pose'])
    sim = ros.create_node(
        'sim_time_listener', parameter_overrides=[Parameter('use_sim_time', value=True)]
    )
    sim.create_timer(0.1, lambda: None)  # lets pytest-timeout interrupt a spin
    try:
        clock = Collector(sim, Clock, '/clock', qos=100)
        seen = []  # (pose stamp, sim time then)
        sim.create_subscription(
            PoseStamped,
            '/object_a/pose',
            lambda msg: seen.append(
                (stamp_to_ns(msg.header.stamp), sim.get_clock().now().nanoseconds)
            ),
            10,
        )
        # rate 2, 20 Hz: a tick every 0.1 s of bag time, plus the off-grid message at 0.35 s;
        # /clock has two subscriptions here: the collector and the node's time source
        replay_until_done(
            sim,
            [
                str(tmp_path / 'clock_bag'),
                '--rate',
                '2',
                '--clock',
                '20',
                '--wait-for',
                '/object_a/pose,/clock:2',
            ],
        )
        got = [stamp_to_ns(m.clock) for m in clock.messages]
        # the start time is held for CLOCK_LEAD (0.25 s, 5 ticks at 20 Hz) before the first pose
        held = next(i for i, t in enumerate(got) if t != START_NS)
        assert 2 <= held <= 6, got[:8]
        got, arrivals = got[held - 1:], clock.arrivals[held - 1:]
        grid = [START_NS + k * 100_000_000 for k in range(16)]
        assert got == sorted(set(grid) | set(stamps))
        # bag seconds per wall second
        slope = np.polyfit(
            np.subtract(arrivals, arrivals[0]), np.subtract(got, got[0]) / 1e9, 1
        )[0]
        assert abs(slope - 2.0) < 0.4, slope
        # the use_sim_time node's clock follows: at each pose it reads that pose's bag time, or
        # the /clock tick before it when its executor took the pose first (rclpy does not order
        # two topics' messages that arrive together; seen once under load: 0.8 s at the 0.9 s
        # pose)
        assert [t for t, _ in seen] == stamps
        for t, now in seen:
            assert now in (t, max(c for c in got if c < t) if t > got[0] else t), (t, now)
        assert sim.get_clock().now().nanoseconds == stamps[-1]
    finally:
        sim.destroy_node()


def test_looped_clock_repeats_each_pass_and_jumps_back_only_to_the_start(tmp_path, node):
    stamps = pose_bag(tmp_path / 'bag', [0.0, 0.1, 0.25], ['/object_a/pose'])
    clock = Collector(node, Clock, '/clock', qos=100)
    poses = Collector(node, PoseStamped, '/object_a/pose', qos=100)
    # rate 2, 20 Hz: a tick every 0.1 s of bag time; a pass takes 0.125 s of wall time
    proc = NodeProcess(
        [*REPLAY, str(tmp_path / 'bag'), '--rate', '2', '--clock', '20', '--loop',
         '--wait-for', '/object_a/pose,/clock']
    )
    try:
        spin_until(node, lambda: len(poses.messages) >= 5 * 3, 15.0, 'five passes')
        assert proc.stop() == 0, proc.output
    finally:
        proc.kill()
    got = [stamp_to_ns(m.clock) for m in clock.messages]
    starts = [i for i in range(1, len(got)) if got[i] < got[i - 1]]
    passes = [got[a:b] for a, b in zip([0, *starts], [*starts, len(got)])]
    one_pass = [START_NS, START_NS + 100_000_000, START_NS + 200_000_000, stamps[-1]]
    # the first pass begins with the start time held (CLOCK_LEAD), every later one is the same
    assert set(passes[0][:-3]) == {START_NS} and passes[0][-3:] == one_pass[1:]
    assert len(passes) >= 5 and all(p == one_pass for p in passes[1:-1]), passes
    assert passes[-1] == one_pass[:len(passes[-1])]
    assert [stamp_to_ns(m.header.stamp) for m in poses.messages[:15]] == stamps * 5


@pytest.mark.parametrize(
    'gate, late_topic',
    [
        (['--wait-for', '/object_a/pose'], '/object_a/pose'),  # while another topic has a listener
        (
            ['--topics', '/object_b/pose', '--wait-for', '/object_b/pose:2'],
            '/object_b/pose',
        ),  # 1 of 2
    ],
)
def test_wait_for_holds_the_replay_until_the_awaited_subscriptions_are_there(
    node, gate, late_topic
):
    early = Collector(node, PoseStamped, '/object_b/pose')  # a listener that is there first
    proc = NodeProcess(
        [*REPLAY, str(OBJECT_BAG), '--rate', '4', *gate, '--wait-subscribers', '30']
    )
    try:
        early.wait_publisher()
        spin_for(node, 1.5)
        assert not proc.lines_matching('^READY') and early.messages == [], proc.output
        late = Collector(node, PoseStamped, late_topic)
        assert finish(node, proc) == 0, proc.output
    finally:
        proc.kill()
    assert len(late.messages) == len(early.messages) == 50
    assert [stamp_to_ns(m.header.stamp) for m in late.messages] == [
        stamp_to_ns(m.header.stamp) for _, m in bag_messages(late_topic)
    ]


def test_wait_for_gives_up_at_the_deadline_without_replaying(node):
    early = Collector(node, PoseStamped, '/object_b/pose')
    proc = NodeProcess(
        [*REPLAY, str(OBJECT_BAG), '--wait-for', '/object_a/pose', '--wait-subscribers', '1']
    )
    assert finish(node, proc, timeout=15.0) == 3
    assert proc.lines_matching(
        re.escape(
            'error: too few subscriptions after 1.0 s: '
            '/object_a/pose (0 of 1); nothing replayed'
        )
    ), proc.output
    assert early.messages == [] and not proc.lines_matching('^READY')
