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
predictor_node latency and memory: pose in -> Path out at 30 Hz with the shipped config.

With and without via-points and obstacles, and RSS growth over 10 000 pose
messages.

    .venv/bin/python bench/bench_ros_latency.py [--seconds 120] [--rate 30]
                                                [--floor-seconds S] [--rss-messages 10000]
                                                [--max-rate HZ]

The model is learned from the embedded sample bags with the learner's
default options.  predictor_node runs as its own process with
config/predictor.yaml as shipped (only model_path set; --max-rate overrides
the file's rate limit).  Each tick publishes object_b (unchanged) then
object_a (moved 2 mm, alternately back and forth); the latency is from just
before object_a's publish to the arrival of the Path stamped with object_a's
stamp in this process, so it covers DDS both ways, the prediction and
building the Path.  A pose whose Path never comes counts as unanswered.

Scenarios, each for --seconds: 'plain' (the model alone), and
'2 via-points + 2 obstacles': two via-points on ~/via_points and two
spheres on ~/obstacles placed 45 mm beside the conditioned prediction, so
every prediction is conditioned and then pushed clear (negative
conditioning).  The Path received there is compared with the core's
avoid_obstacles result for the same scene.

Baseline, run first in the same process (for --floor-seconds, default
--seconds): an echo node answering each pose with an empty Path at once,
i.e. the DDS + rclpy round trip the machine allows at that moment; each
scenario is also printed as a ratio to it and as the time the predictor adds
to it (p50 and p99 differences).  The load average is printed before and
after: the machine may be shared.

Memory: after the latency runs, pose messages go out in lock step with their
Paths and the predictor's VmRSS is read from /proc before and after.
Targets (issue 11): p50 <= 3 ms, p99 <= 10 ms, every pose answered, in both
scenarios; RSS growth < 5 MB.  Not a timed test: figures depend on the machine.
"""

import argparse
import os
from pathlib import Path
import struct
import sys
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

TARGET_P50_MS, TARGET_P99_MS, TARGET_RSS_MB = 3.0, 10.0, 5.0
STEP = np.array([0.002, 0.0, 0.0])
WARMUP = 200
#: Via-points (phase, offset from the plain prediction, m) and obstacles (phase, sideways
#: offset from the conditioned prediction, m; radius m) of the loaded scenario.
VIAS = ((0.3, (0.0, 0.02, 0.0)), (0.8, (0.0, 0.0, 0.02)))
OBSTACLES = ((0.45, 0.045, 0.03), (0.6, -0.045, 0.03))
VIA_STD = 0.01  # config/predictor.yaml's via_point_std
#: The baseline: a node that answers object_a's pose at once with an empty Path carrying its
#: header, on the predictor's topic, so its latency is the DDS and rclpy round trip this
#: machine allows right now.
ECHO_NODE = """
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
rclpy.init()
node = rclpy.create_node('predictor_node')
pub = node.create_publisher(Path, '/predictor_node/path', 10)
node.create_subscription(PoseStamped, '/object_a/pose',
                         lambda m: pub.publish(Path(header=m.header)), 10)
node.create_subscription(PoseStamped, '/object_b/pose', lambda m: None, 10)
print('READY', flush=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


def rss_mb(pid):
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f'no VmRSS for pid {pid}')


class Stream:
    """Publishes scenes with increasing stamps and times each one's Path."""

    def __init__(self, node, scene):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg

        from msg_adapters.bags import START_NS
        from msg_adapters.ros import pose_stamped_msg
        from tp_promp_ros.testing.client import wait_matched
        from tp_promp_ros.datasets.sample_bags import OBJECT_TOPICS

        self.node, self.scene, self.msg = node, scene, pose_stamped_msg
        self.pubs = {f: node.create_publisher(PoseStamped, t, 10)
                     for f, t in OBJECT_TOPICS.items()}
        self.sent, self.latency, self.last_path = {}, {}, None
        # raw: the serialized Path as it arrives, its stamp read from the CDR header (no Python
        # deserialisation)
        node.create_subscription(PathMsg, '/predictor_node/path', self._on_path, 10, raw=True)
        for pub in self.pubs.values():
            wait_matched(node, pub, timeout=20.0)
        self.stamp, self.k = START_NS, 0

    def _on_path(self, raw):
        # after the 4-byte CDR encapsulation header
        sec, nanosec = struct.unpack_from('<iI', raw, 4)
        stamp = sec * 1_000_000_000 + nanosec
        if stamp in self.sent:
            self.latency[stamp] = time.monotonic() - self.sent.pop(stamp)
        self.last_path = raw

    def publish(self):
        """
        Publish one tick: object_b unchanged, object_a moved.

        Returns the stamp the Path will carry.
        """
        b, a = self.scene['object_b'], self.scene['object_a']
        self.stamp += 1_000_000
        self.pubs['object_b'].publish(self.msg(b.b, b.quaternion, 'world', self.stamp))
        self.stamp += 1_000_000
        self.k += 1
        position = a.b + STEP * (self.k % 2)
        self.sent[self.stamp] = time.monotonic()
        self.pubs['object_a'].publish(self.msg(position, a.quaternion, 'world', self.stamp))
        return self.stamp

    def run(self, seconds, rate):
        """
        Publish poses at ``rate`` Hz for ``seconds``.

        Returns (latencies ms of the answered ones, number sent).
        """
        import rclpy

        from tp_promp_ros.testing.client import spin_until

        for _ in range(WARMUP):  # warm-up, lock step
            stamp = self.publish()
            spin_until(self.node, lambda: stamp in self.latency, 5.0, 'a warm-up path')
        self.latency.clear()
        self.sent.clear()
        period, n = 1.0 / rate, int(seconds * rate)
        next_tick = time.monotonic()
        for _ in range(n):
            self.publish()
            next_tick += period
            while (left := next_tick - time.monotonic()) > 0:
                rclpy.spin_once(self.node, timeout_sec=left)
        try:
            spin_until(self.node, lambda: not self.sent, 2.0, 'the last paths')
        except TimeoutError:
            pass  # unanswered: counted below
        return np.array(list(self.latency.values())) * 1e3, n


def loaded_scene(model, scene):
    """
    Build the scenario's via-points and obstacles.

    Returns the via-points (ViaPoint list, the ~/via_points Path) and obstacles
    (Obstacle list, MarkerArray).
    """
    from nav_msgs.msg import Path as PathMsg
    from std_msgs.msg import Header
    from visualization_msgs.msg import Marker, MarkerArray

    from msg_adapters.ros import pose_stamped_msg
    from tp_promp_ros.core.demos import ViaPoint
    from tp_promp_ros.core.obstacles import Obstacle

    z = np.linspace(0.0, 1.0, 101)
    plain = model.predict(scene, z)[0]
    vias = [ViaPoint(phase, plain[int(round(phase * 100))] + offset, std=VIA_STD)
            for phase, offset in VIAS]
    conditioned = model.condition(scene, vias).predict(scene, z)[0]
    obstacles = []
    for phase, side, radius in OBSTACLES:
        k = int(round(phase * 100))
        tangent = conditioned[k + 1] - conditioned[k - 1]
        normal = np.cross(tangent, [0.0, 0.0, 1.0])
        obstacles.append(Obstacle(conditioned[k] + side * normal / np.linalg.norm(normal), radius,
                                  name=f'o{k}'))
    path = PathMsg(header=Header(frame_id='world'))
    path.poses = [pose_stamped_msg(v.position, (0, 0, 0, 1), 'world',
                                   int(round(v.phase * model.duration * 1e9)))
                  for v in vias]
    markers = MarkerArray()
    for i, o in enumerate(obstacles):
        m = Marker(header=Header(frame_id='world'), ns='bench', id=i, type=Marker.SPHERE,
                   action=Marker.ADD)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = o.centre.tolist()
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 2.0 * o.radius
        markers.markers.append(m)
    return vias, path, obstacles, markers


def print_latency(name, lat, n, floor=None):
    """
    Print one scenario's line.

    With ``floor`` (the echo baseline's p50, p99) also the ratio to it.
    """
    p50, p99 = np.percentile(lat, 50), np.percentile(lat, 99)
    answered = len(lat) / n
    line = (f'{name:28s} {n:6d} poses, answered {100 * answered:6.2f} %: '
            f'p50 {p50:5.2f} ms, p99 {p99:5.2f} ms, max {lat.max():6.2f} ms')
    if floor is None:
        print(line)
        return p50, p99
    ok = p50 <= TARGET_P50_MS and p99 <= TARGET_P99_MS and len(lat) == n
    print(f'{line}; {p50 / floor[0]:.1f}x / {p99 / floor[1]:.1f}x the echo baseline, '
          f'{p50 - floor[0]:+.2f} / {p99 - floor[1]:+.2f} ms over it  '
          f'[targets p50 <= {TARGET_P50_MS:g}, p99 <= {TARGET_P99_MS:g}, '
          f'all answered: {"PASS" if ok else "MISS"}]')


def print_load(when):
    """Print the 1, 5 and 15 minute load averages (the machine's cores may be shared)."""
    print(f'load average {when}: ' + ', '.join(f'{v:.2f}' for v in os.getloadavg())
          + f' ({os.cpu_count()} cores)')


def run(args):
    import rclpy
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray

    from msg_adapters.arrays import path_to_arrays
    from tp_promp_ros.core.frames import RigidTransform
    from tp_promp_ros.core.obstacles import AvoidanceConfig, avoid_obstacles
    from tp_promp_ros.datasets.sample_bags import DEMO_BAGS, GRIPPER_TOPIC, OBJECT_TOPICS
    from tp_promp_ros.datasets.sample_data import load_sample_demos
    from tp_promp_ros.share import config_file
    from tp_promp_ros.testing.client import spin_until, wait_matched
    from tp_promp_ros.testing.launch import start_node
    from tp_promp_ros.nodes.training import TrainingConfig, train

    with tempfile.TemporaryDirectory() as tmp:
        model_file = Path(tmp) / 'model.npz'
        trained = train(TrainingConfig(str(DEMO_BAGS), str(model_file), GRIPPER_TOPIC,
                                       OBJECT_TOPICS))
        model = trained.model
        print(f'model: {len(trained.demos)} demos, basis {model.basis}, {model.dim}-D; '
              f'predictor with config/predictor.yaml'
              + (f', max_rate {args.max_rate:g} Hz' if args.max_rate else ' as shipped'))
        print_load('before')
        rclpy.init()
        node = rclpy.create_node('bench_ros_latency')
        scene = load_sample_demos()[1].frames
        echo, _ = start_node(['-c', ECHO_NODE], timeout=60.0)
        try:
            floor = print_latency(f'echo baseline, {args.rate:g} Hz',
                                  *Stream(node, scene).run(args.floor_seconds or args.seconds,
                                                           args.rate))
        finally:
            echo.stop()
            node.destroy_node()
        extra = ['-p', f'max_rate:={args.max_rate}'] if args.max_rate else []
        proc, _ = start_node(['-m', 'tp_promp_ros.nodes.predictor_node', '--ros-args',
                              '--params-file', str(config_file('predictor.yaml')),
                              '-p', f'model_path:={model_file}', *extra],
                             timeout=60.0)
        node = rclpy.create_node('bench_ros_latency')
        try:
            stream = Stream(node, scene)
            lat, n = stream.run(args.seconds, args.rate)
            print_latency(f'plain, {args.rate:g} Hz', lat, n, floor)

            vias, via_path, obstacles, markers = loaded_scene(model, scene)
            via_pub = node.create_publisher(PathMsg, '/predictor_node/via_points', 10)
            obstacle_pub = node.create_publisher(MarkerArray, '/predictor_node/obstacles', 10)
            for pub in (via_pub, obstacle_pub):
                wait_matched(node, pub)
            mark = proc.mark()
            via_pub.publish(via_path)
            obstacle_pub.publish(markers)
            proc.wait_for(r'~/obstacles: 2 obstacle\(s\)', since=mark)
            lat, n = stream.run(args.seconds, args.rate)
            print_latency('2 via-points + 2 obstacles', lat, n, floor)
            print_load('after the latency runs')
            stamp = stream.publish()  # the scene of the last tick, once more
            spin_until(node, lambda: stamp in stream.latency, 5.0, 'a path')
            a = scene['object_a']
            last = {**scene, 'object_a': RigidTransform(a.A, a.b + STEP * (stream.k % 2))}
            expected = avoid_obstacles(model.condition(last, vias), last, obstacles,
                                       AvoidanceConfig())
            _, positions, _ = path_to_arrays(deserialize_message(stream.last_path, PathMsg))
            mean = expected.model.predict(last, np.linspace(0, 1, len(positions)))[0]
            print(f"  its Path equals the core's obstacle-aware prediction to "
                  f'{np.abs(positions - mean[:, :3]).max():.1e} m '
                  f'({expected.explanation.split(";")[0]}; '
                  f'{", ".join(m.reason for m in expected.modes)})')

            before = rss_mb(proc.proc.pid)
            t0 = time.monotonic()
            for _ in range(args.rss_messages // 2):  # two pose messages per tick
                stamp = stream.publish()
                spin_until(node, lambda: stamp in stream.latency, 5.0, 'a path')
                stream.latency.clear()
            after = rss_mb(proc.proc.pid)
            print(f'RSS over {args.rss_messages} pose messages ({args.rss_messages // 2} paths, '
                  f'{time.monotonic() - t0:.1f} s): {before:.1f} -> {after:.1f} MB, '
                  f'growth {after - before:+.2f} MB  '
                  f'[target < {TARGET_RSS_MB:g}: '
                  f'{"PASS" if after - before < TARGET_RSS_MB else "MISS"}]')
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
            proc.stop()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--seconds', type=float, default=120.0,
                    help='duration of each latency scenario (s)')
    ap.add_argument('--rate', type=float, default=30.0, help='pose input rate (Hz)')
    ap.add_argument('--floor-seconds', type=float,
                    help='duration of the echo baseline (s; default: --seconds)')
    ap.add_argument('--rss-messages', type=int, default=10_000,
                    help='pose messages for the RSS figure')
    ap.add_argument('--max-rate', type=float,
                    help="override the predictor's max_rate parameter (Hz)")
    args = ap.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    run(args)
    return 0


if __name__ == '__main__':
    sys.exit(main())
