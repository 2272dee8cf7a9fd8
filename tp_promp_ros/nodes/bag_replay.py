"""bag_replay: publish a bag's messages on their topics with the recorded timing (where ``ros2 bag play`` is missing).

    bag_replay BAG [--rate R] [--loop] [--topics T [T ...]] [--wait-subscribers S] [--qos-depth N]

Messages go out as the recorded serialized bytes (no decoding), reliable and
volatile, spaced by their bag timestamps divided by ``--rate``.  Before the
first message it waits up to ``--wait-subscribers`` seconds until every
replayed topic has a subscriber, so a freshly started replay does not publish
into the void.  Prints ``READY ...`` once publishing starts and
``DONE <n> messages`` at the end (never with ``--loop``).
"""

import argparse
import importlib
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosbags.rosbag2 import Reader, ReaderError

#: Seconds to wait at the end for subscribers to acknowledge the last messages.
ACK_TIMEOUT = 2.0


def msg_class(msgtype):
    """'nav_msgs/msg/Path' -> the rclpy message class."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='bag_replay', description=__doc__.split('\n')[0])
    parser.add_argument('bag', help='bag directory (sqlite3 or mcap)')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (2 = twice as fast)')
    parser.add_argument('--loop', action='store_true', help='start over at the end, until interrupted')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='replay only these topics')
    parser.add_argument('--wait-subscribers', type=float, default=5.0, metavar='S',
                        help='seconds to wait for a subscriber on every topic (0: do not wait)')
    parser.add_argument('--qos-depth', type=int, default=100, help='publisher history depth')
    args = parser.parse_args(argv)
    if not args.rate > 0:
        parser.error(f'--rate must be > 0, got {args.rate}')
    if args.qos_depth < 1:
        parser.error(f'--qos-depth must be >= 1, got {args.qos_depth}')
    return args


def wait_for_subscribers(node, publishers, timeout):
    """Spin until every publisher is matched or ``timeout`` passes; the topics still unmatched."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        lonely = [p.topic_name for p in publishers if p.get_subscription_count() == 0]
        if not lonely:
            return []
        rclpy.spin_once(node, timeout_sec=0.02)
    return [p.topic_name for p in publishers if p.get_subscription_count() == 0]


def replay(node, reader, connections, publishers, rate):
    """One pass over the bag in recorded timing; the number of messages published."""
    t_bag0, t_wall0, count = None, time.monotonic(), 0
    for conn, t_ns, raw in reader.messages(connections=connections):
        t_bag0 = t_ns if t_bag0 is None else t_bag0
        delay = t_wall0 + (t_ns - t_bag0) / 1e9 / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        publishers[conn.id].publish(raw)
        count += 1
    return count


def main(argv=None):
    argv = sys.argv if argv is None else argv
    args = parse_args(remove_ros_args(argv)[1:])
    try:
        reader = Reader(args.bag)
        reader.open()
    except (ReaderError, FileNotFoundError, OSError) as exc:
        print(f'error: cannot open bag {args.bag}: {exc}', file=sys.stderr, flush=True)
        return 2
    connections = [c for c in reader.connections if not args.topics or c.topic in args.topics]
    unknown = sorted(set(args.topics or ()) - {c.topic for c in reader.connections})
    if unknown or not connections:
        print(f'error: topic(s) {unknown} not in bag {args.bag}; it has {sorted(c.topic for c in reader.connections)}',
              file=sys.stderr, flush=True)
        reader.close()
        return 2
    rclpy.init(args=argv)
    node = rclpy.create_node('bag_replay')
    qos = QoSProfile(depth=args.qos_depth, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    try:
        publishers = {c.id: node.create_publisher(msg_class(c.msgtype), c.topic, qos) for c in connections}
        if args.wait_subscribers > 0:
            lonely = wait_for_subscribers(node, list(publishers.values()), args.wait_subscribers)
            if lonely:
                node.get_logger().warning(f'no subscriber after {args.wait_subscribers} s on {lonely}; '
                                          'replaying anyway')
        print(f'READY bag_replay {args.bag} topics={sorted(c.topic for c in connections)} rate={args.rate}', flush=True)
        total = replay(node, reader, connections, publishers, args.rate)
        while args.loop:
            total += replay(node, reader, connections, publishers, args.rate)
        for pub in publishers.values():   # reliable delivery of the tail before the publishers go away
            pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        print(f'DONE {total} messages', flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        reader.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
