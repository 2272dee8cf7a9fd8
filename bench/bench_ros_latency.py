"""predictor_node latency and memory: pose in -> Path out at 30 Hz, and RSS growth over 10 000 pose messages.

    .venv/bin/python bench/bench_ros_latency.py [--samples 300] [--rate 30] [--rss-messages 10000]

The model is learned from the embedded sample bags with the learner's
default options (config/learner.yaml).  predictor_node runs as its own
process with config/predictor.yaml, except max_rate (raised so the rate
limit does not hold back a 30 Hz stream).  Each tick publishes object_b
(unchanged) then object_a (moved 2 mm, alternately back and forth); the
latency is from just before object_a's publish to the arrival of the Path
stamped with object_a's stamp in this process (deserialised), so it covers
DDS both ways, the prediction and building the Path.

Memory: after a warm-up, pose messages go out in lock step with their
Paths (each one processed, none dropped) and the predictor's VmRSS is read
from /proc before and after.  Targets (issue 3): p50 <= 5 ms, p99 <= 20 ms,
RSS growth < 5 MB.  Not a timed test: figures depend on the machine.
"""

import argparse
import os
import struct
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

TARGET_P50_MS, TARGET_P99_MS, TARGET_RSS_MB = 5.0, 20.0, 5.0
STEP = np.array([0.002, 0.0, 0.0])
WARMUP = 200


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
        self.pubs = {f: node.create_publisher(PoseStamped, t, 10) for f, t in OBJECT_TOPICS.items()}
        self.sent, self.latency = {}, {}
        # raw: the serialized Path as it arrives, its stamp read from the CDR header (no Python deserialisation)
        node.create_subscription(PathMsg, '/predictor_node/path', self._on_path, 10, raw=True)
        for pub in self.pubs.values():
            wait_matched(node, pub, timeout=20.0)
        self.stamp, self.k = START_NS, 0

    def _on_path(self, raw):
        sec, nanosec = struct.unpack_from('<iI', raw, 4)          # after the 4-byte CDR encapsulation header
        stamp = sec * 1_000_000_000 + nanosec
        if stamp in self.sent:
            self.latency[stamp] = time.monotonic() - self.sent.pop(stamp)

    def publish(self):
        """One tick: object_b unchanged, object_a moved; the stamp the Path will carry."""
        b, a = self.scene['object_b'], self.scene['object_a']
        self.stamp += 1_000_000
        self.pubs['object_b'].publish(self.msg(b.b, b.quaternion, 'world', self.stamp))
        self.stamp += 1_000_000
        self.k += 1
        position = a.b + STEP * (self.k % 2)
        self.sent[self.stamp] = time.monotonic()
        self.pubs['object_a'].publish(self.msg(position, a.quaternion, 'world', self.stamp))
        return self.stamp


def run(args):
    import rclpy

    from tp_promp_ros.datasets.sample_data import load_sample_demos
    from tp_promp_ros.testing.client import spin_until
    from tp_promp_ros.testing.launch import start_node
    from tp_promp_ros.datasets.sample_bags import DEMO_BAGS, GRIPPER_TOPIC, OBJECT_TOPICS
    from tp_promp_ros.share import config_file
    from tp_promp_ros.nodes.training import TrainingConfig, train

    with tempfile.TemporaryDirectory() as tmp:
        model = Path(tmp) / 'model.npz'
        report = train(TrainingConfig(str(DEMO_BAGS), str(model), GRIPPER_TOPIC, OBJECT_TOPICS))
        print(f'model: {len(report.demos)} demos, basis {report.model.basis}, {report.model.dim}-D')
        proc, _ = start_node(['-m', 'tp_promp_ros.nodes.predictor_node', '--ros-args', '--params-file',
                              str(config_file('predictor.yaml')), '-p', f'model_path:={model}',
                              '-p', f'max_rate:={args.max_rate}'], timeout=60.0)
        rclpy.init()
        node = rclpy.create_node('bench_ros_latency')
        try:
            stream = Stream(node, load_sample_demos()[1].frames)
            for _ in range(WARMUP):                                  # warm-up, lock step
                stamp = stream.publish()
                spin_until(node, lambda: stamp in stream.latency, 5.0, 'a warm-up path')
            stream.latency.clear()

            period = 1.0 / args.rate                                  # latency at the input rate
            next_tick = time.monotonic()
            for _ in range(args.samples):
                stream.publish()
                next_tick += period
                while (left := next_tick - time.monotonic()) > 0:
                    rclpy.spin_once(node, timeout_sec=left)
            spin_until(node, lambda: not stream.sent, 2.0, 'the last paths')
            lat = np.array(list(stream.latency.values())) * 1e3
            p50, p99 = np.percentile(lat, 50), np.percentile(lat, 99)
            print(f'latency pose -> Path at {args.rate:g} Hz, {len(lat)} samples: p50 {p50:.2f} ms, '
                  f'p99 {p99:.2f} ms, max {lat.max():.2f} ms  [targets p50 <= {TARGET_P50_MS:g}: '
                  f'{"PASS" if p50 <= TARGET_P50_MS else "MISS"}, p99 <= {TARGET_P99_MS:g}: '
                  f'{"PASS" if p99 <= TARGET_P99_MS else "MISS"}]')

            before = rss_mb(proc.proc.pid)
            t0 = time.monotonic()
            for _ in range(args.rss_messages // 2):                   # two pose messages per tick
                stamp = stream.publish()
                spin_until(node, lambda: stamp in stream.latency, 5.0, 'a path')
                stream.latency.clear()
            after = rss_mb(proc.proc.pid)
            print(f'RSS over {args.rss_messages} pose messages ({args.rss_messages // 2} paths, '
                  f'{time.monotonic() - t0:.1f} s): {before:.1f} -> {after:.1f} MB, growth {after - before:+.2f} MB  '
                  f'[target < {TARGET_RSS_MB:g}: {"PASS" if after - before < TARGET_RSS_MB else "MISS"}]')
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
            proc.stop()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--samples', type=int, default=300, help='latency samples at --rate')
    ap.add_argument('--rate', type=float, default=30.0, help='pose input rate (Hz)')
    ap.add_argument('--rss-messages', type=int, default=10_000, help='pose messages for the RSS figure')
    ap.add_argument('--max-rate', type=float, default=1000.0, help="the predictor's max_rate parameter (Hz)")
    args = ap.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    run(args)
    return 0


if __name__ == '__main__':
    sys.exit(main())
