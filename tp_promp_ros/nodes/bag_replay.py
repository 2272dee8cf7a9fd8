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
bag_replay: play a bag's messages on their topics with the recorded timing and QoS.

    bag_replay BAG [--rate R] [--loop] [--topics T [T ...]] [--clock [HZ]]
               [--wait-for TOPIC[:N][,TOPIC[:N]...]] [--subscribers N]
               [--wait-subscribers S] [--qos-depth N]

A stand-in for ``ros2 bag play`` (not on PyPI).  Messages go out as the
recorded serialized bytes (no decoding), spaced by their bag timestamps divided
by ``--rate``.

QoS: each topic is offered with the profile its publisher offered while it was
recorded (reliability, durability, deadline, liveliness and its lease, from the
bag's ``offered_qos_profiles``), so a best-effort sensor stays best-effort and
a latched topic stays transient-local.  History is local to a publisher and
is always keep-last ``--qos-depth``.  A topic recorded without a profile (as
rosbags writes them), with a policy this rclpy cannot offer, or with several
publishers that disagreed is offered reliable + volatile and the reason is
logged (rosbag2 falls back the same way), as is one whose recorded deadline
or lease rclpy cannot hold.

Topics: a topic that cannot be published, because its message package is not
installed here or its name is not a valid ROS name, is skipped with a WARN
naming it and its type; the others are replayed, and a bag with none left is
refused.  Every string from the bag or the library that is logged (topics,
types, paths, error texts) has its control characters escaped.

Clock: ``--clock`` publishes ``rosgraph_msgs/Clock`` on ``/clock`` with the
bag time (the recorded receive timestamps, not the header stamps): HZ times
per wall-clock second (default 40, as ``ros2 bag play --clock``), and once at
each message's own timestamp right before that message goes out, so a
``use_sim_time`` node never sees a message from its future.  Before the first
message the start time goes out at that rate for ``CLOCK_LEAD`` wall seconds:
the replayer sees a subscription matched before the subscriber has matched the
replayer, and a best-effort clock subscription (rclpy's time source) would
otherwise lose the only tick before the first message and read 0 there.  With
``--loop`` the clock jumps back to the bag's start at every pass, as the
messages do (by design: every pass publishes the same ticks, and within a pass
the clock never goes back).
/clock is offered reliable, which both rclpy's best-effort clock subscription
and a default one match.

Start: before the first message it waits up to ``--wait-subscribers`` seconds
(default 5) until enough subscriptions are matched.  With ``--wait-for``, each
named topic (a replayed topic or ``/clock``) needs N of them (``TOPIC:N``, else
``--subscribers``, default 1) and the replay exits with status 3 if that does
not happen in time; without it, every replayed topic needs ``--subscribers``
and the replay starts anyway after the deadline, with a warning.  Name the
topic only the node under test listens on, or count its subscription in, so an
early listener elsewhere cannot start the replay before that node is there.
Only compatible (matched) subscriptions count.

Damaged bags: whatever the bag library raises is a reason, never a
traceback.  A bag that does not open, or lists no messages on the replayed
topics, is refused (``error: ...`` on stderr, status 2).  A pass that cannot
read every message the bag lists (the library fails part way, the data ends
early, or a message is stamped outside the bag's listed time span: a damaged
timestamp, skipped rather than waited for) replays what it could read, logs a
WARN saying how many of them were lost and why, prints ``DONE <n> messages,
<k> unreadable`` and exits with status 2, ``--loop`` or not.

Prints ``READY ...`` once publishing starts and ``DONE <n> messages`` at the
end (never with ``--loop`` unless messages were lost).  Exit status: 0 done or
interrupted (SIGINT or SIGTERM), 2 bad arguments, an unreadable bag or lost
messages, 3 the ``--wait-for`` subscribers never came.
"""

import argparse
import importlib
import os
import re
import signal
import stat
import sys
import time

from builtin_interfaces.msg import Time
from msg_adapters.logtext import printable
import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import NameValidationException
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rclpy.signals import SignalHandlerOptions
from rclpy.type_support import check_is_valid_msg_type
from rclpy.utilities import remove_ros_args
from rclpy.validate_topic_name import validate_topic_name
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock

from .ros_arguments import refused, RosArgumentsError

#: Seconds to wait at the end for subscribers to acknowledge the last messages.
ACK_TIMEOUT = 2.0
CLOCK_TOPIC = '/clock'
#: /clock ticks per wall-clock second when ``--clock`` is given without a value.
CLOCK_HZ = 40.0
#: Wall seconds the start time is held on /clock before the first message.
CLOCK_LEAD = 0.25
#: Exit status when the ``--wait-for`` subscribers are not there by the deadline.
EXIT_NO_SUBSCRIBERS = 3
#: Exit status of a replay that could not read every message (after replaying the rest).
EXIT_DAMAGED = 2
#: ROS message type names a bag may give: only these are imported.
_MSGTYPE = re.compile(r'([A-Za-z_][A-Za-z0-9_]*)/msg/([A-Za-z_][A-Za-z0-9_]*)')
#: Accepted ranges of the numeric arguments (both ends included): finite, and small enough
#: that no timer, /clock grid or rmw integer overflows (rmw's depth is an int32 in rclpy).
RATE_RANGE = (1e-3, 1e3)
CLOCK_HZ_RANGE = (0.1, 1e3)
SUBSCRIBERS_RANGE = (1, 1000)
WAIT_RANGE = (0.0, 3600.0)
QOS_DEPTH_RANGE = (1, 100_000)


def msg_class(msgtype):
    """
    'nav_msgs/msg/Path' -> the rclpy message class.

    Raises LookupError with the reason for a name that is not a message type
    or one whose package is not installed.
    """
    match = _MSGTYPE.fullmatch(msgtype)
    if not match:
        raise LookupError('not a ROS message type name')
    package, name = match.groups()
    try:
        cls = getattr(importlib.import_module(f'{package}.msg'), name)
        check_is_valid_msg_type(cls)
    except Exception as exc:   # ImportError, AttributeError, or whatever that module raises
        raise LookupError(f'message type not installed ({type(exc).__name__}: {exc})') from None
    return cls


def _in_range(kind, low, high):
    """Return an argparse type: ``kind`` (int or float) within [low, high], finite."""
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not low <= value <= high:   # false for nan too
            raise argparse.ArgumentTypeError(f'expected a number in [{low:g}, {high:g}], '
                                             f'got {printable(text)!r}')
        return value
    return parse


def _awaited_topics(text):
    """Parse --wait-for: '/a:2,/b' -> {'/a': 2, '/b': None} (None: --subscribers)."""
    low, high = SUBSCRIBERS_RANGE
    awaited = {}
    for item in text.split(','):
        topic, sep, count = item.strip().partition(':')
        if not topic or (sep and not (re.fullmatch('[0-9]{1,4}', count)
                                      and low <= int(count) <= high)):
            raise argparse.ArgumentTypeError(
                f'expected TOPIC[:N][,TOPIC[:N]...] with N in [{low}, {high}], '
                f'got {printable(text)!r}')
        awaited[topic] = int(count) if sep else None
    return awaited


def parse_args(argv):
    parser = argparse.ArgumentParser(prog='bag_replay', description=__doc__.strip().split('\n')[0])
    parser.add_argument('bag', help='bag directory (sqlite3 or mcap)')
    parser.add_argument('--rate', type=_in_range(float, *RATE_RANGE), default=1.0,
                        help='speed factor (2 = twice as fast), %g to %g' % RATE_RANGE)
    parser.add_argument('--loop', action='store_true',
                        help='start over at the end, until interrupted; /clock jumps back to '
                             "the bag's start at every pass, as the messages do")
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='replay only these topics')
    parser.add_argument('--clock', type=_in_range(float, *CLOCK_HZ_RANGE), nargs='?',
                        const=CLOCK_HZ, metavar='HZ',
                        help='publish the bag time on /clock, HZ times per wall-clock second '
                             f'(default {CLOCK_HZ:g}; %g to %g) and at every message'
                             % CLOCK_HZ_RANGE)
    parser.add_argument('--wait-for', type=_awaited_topics, metavar='TOPIC[:N][,TOPIC[:N]...]',
                        help='start once each of these topics has N subscriptions (default '
                             f'--subscribers); exit {EXIT_NO_SUBSCRIBERS} if not within '
                             '--wait-subscribers')
    parser.add_argument('--subscribers', type=_in_range(int, *SUBSCRIBERS_RANGE), default=1,
                        metavar='N', help='subscriptions an awaited topic needs (default 1; '
                                          '%d to %d)' % SUBSCRIBERS_RANGE)
    parser.add_argument('--wait-subscribers', type=_in_range(float, *WAIT_RANGE), default=5.0,
                        metavar='S', help='seconds to wait for the subscribers (0: do not wait; '
                                          'at most %g)' % WAIT_RANGE[1])
    parser.add_argument('--qos-depth', type=_in_range(int, *QOS_DEPTH_RANGE), default=100,
                        help='publisher history depth (%d to %d)' % QOS_DEPTH_RANGE)
    args = parser.parse_args(argv)
    if args.wait_for and not args.wait_subscribers > 0:
        parser.error(f'--wait-for needs a deadline: --wait-subscribers > 0, '
                     f'got {args.wait_subscribers}')
    return args


# -- QoS ------------------------------------------------------------------------------------------
#: The rclpy policy of each recorded (rosbags) policy, matched by name; UNKNOWN has none.
_POLICIES = {field: {name: member for name, member in enum.__members__.items()
                     if name != 'UNKNOWN'}
             for field, enum in (('reliability', ReliabilityPolicy),
                                 ('durability', DurabilityPolicy),
                                 ('liveliness', LivelinessPolicy))}


def _duration(qos_time):
    return Duration(seconds=qos_time.sec, nanoseconds=qos_time.nsec)


def recorded_qos(profiles, depth):
    """
    Choose the QoSProfile to offer for a connection's recorded ``offered_qos_profiles``.

    Returns (profile, None), or (None, reason) when the recording gives no
    usable profile: none recorded, publishers that disagreed on a policy other
    than history and lifespan (local to a publisher), or a policy rclpy cannot
    offer.  History is keep-last ``depth`` in any case.
    """
    if not profiles:
        return None, 'no QoS profile recorded'
    offered = {(p.reliability.name, p.durability.name, p.liveliness.name, p.deadline,
                p.liveliness_lease_duration) for p in profiles}
    if len(offered) > 1:
        return None, f'{len(profiles)} recorded publishers offered different QoS profiles'
    reliability, durability, liveliness, deadline, lease = offered.pop()
    policies = {}
    for field, name in (('reliability', reliability), ('durability', durability),
                        ('liveliness', liveliness)):
        if name not in _POLICIES[field]:
            return None, f'recorded {field} {name} cannot be offered'
        policies[field] = _POLICIES[field][name]
    try:
        deadline, lease = _duration(deadline), _duration(lease)
    except (OverflowError, ValueError, TypeError):   # from a damaged or foreign recording
        return None, 'recorded deadline or liveliness lease out of range'
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, deadline=deadline,
                      liveliness_lease_duration=lease, **policies), None


def fallback_qos(depth):
    """Reliable, volatile, keep-last ``depth``: for a topic with no usable recorded profile."""
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def describe_qos(qos):
    return f'{qos.reliability.name.lower()} + {qos.durability.name.lower()}'


def connection_qos(node, conn, depth):
    """Choose the profile to offer for one bag connection; log what was chosen and why."""
    qos, reason = recorded_qos(conn.ext.offered_qos_profiles, depth)
    topic = printable(conn.topic)
    if qos is None:
        qos = fallback_qos(depth)
        node.get_logger().info(f'{topic}: {reason}; offering {describe_qos(qos)}')
    else:
        node.get_logger().info(f'{topic}: offering the recorded QoS, {describe_qos(qos)}')
    return qos


# -- time -----------------------------------------------------------------------------------------
def sleep_until(t_wall):
    delay = t_wall - time.monotonic()
    if delay > 0:
        time.sleep(delay)


def stamp(t_ns):
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


class BagClock:
    """/clock at the bag time: on a grid of ``1 / hz`` wall seconds and at every message's time."""

    def __init__(self, node, hz, rate, depth):
        self.pub = node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(
            depth=depth, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE))
        self.period = 1.0 / hz                              # wall time between two ticks
        self.step_ns = max(1, round(rate * 1e9 / hz))   # bag time between two ticks
        self.next_ns = self.last_ns = None

    def hold(self, t_ns, seconds):
        """Publish bag time ``t_ns`` every tick for ``seconds`` of wall time (the clock stands)."""
        end = time.monotonic() + seconds
        while True:
            self.pub.publish(Clock(clock=stamp(t_ns)))
            if time.monotonic() + self.period > end:
                break
            time.sleep(self.period)
        sleep_until(end)
        self.last_ns = t_ns

    def start_pass(self, t_ns):
        """Start a pass over the bag at bag time ``t_ns``: the tick grid starts there."""
        self.next_ns, self.last_ns = t_ns, None

    def run_until(self, t_ns, wall_of):
        """Publish the ticks due before bag time ``t_ns``, then ``t_ns``, each at its wall time."""
        while self.next_ns < t_ns:
            sleep_until(wall_of(self.next_ns))
            self._publish(self.next_ns)
            self.next_ns += self.step_ns
        sleep_until(wall_of(t_ns))
        self._publish(t_ns)

    def _publish(self, t_ns):
        if self.last_ns is None or t_ns > self.last_ns:   # never twice, never backwards
            self.pub.publish(Clock(clock=stamp(t_ns)))
            self.last_ns = t_ns


def read_messages(reader, connections, problems):
    """
    Yield the bag's (connection, t_ns, raw) in time order, until the bag library fails.

    Whatever rosbags raises on a damaged bag (its ReaderError, but also
    UnicodeDecodeError, OverflowError, struct.error, ...) ends the pass: the
    reason is appended to ``problems``.  A message stamped outside the time
    span the bag lists is skipped and counted there too: a damaged timestamp
    would otherwise be waited for, years ahead.
    """
    start, end = reader.start_time, reader.end_time   # end exclusive
    messages, outside = reader.messages(connections=connections), 0
    try:
        while True:
            try:
                conn, t_ns, raw = next(messages)
            except StopIteration:
                return
            except Exception as exc:   # any failure inside the library is a damaged bag
                problems.append(f'{type(exc).__name__}: {printable(exc)}')
                return
            if start <= t_ns < end:
                yield conn, t_ns, raw
            else:
                outside += 1
    finally:
        if outside:
            problems.append(f'{outside} stamped outside the span the bag lists, '
                            f'[{start}, {end}) ns')


def replay(reader, connections, publishers, rate, clock=None, lead=0.0):
    """
    One pass over the bag in recorded timing: (messages published, read problems or None).

    With a clock, its start time is held for ``lead`` wall seconds before the first message.
    """
    t_bag0, t_wall0, count, problems = None, None, 0, []

    def wall_of(t_ns):
        return t_wall0 + (t_ns - t_bag0) / 1e9 / rate

    for conn, t_ns, raw in read_messages(reader, connections, problems):
        if t_bag0 is None:
            t_bag0 = t_ns
            if clock:
                clock.start_pass(t_ns)
                if lead > 0:
                    clock.hold(t_ns, lead)
            t_wall0 = time.monotonic()
        if clock:
            clock.run_until(t_ns, wall_of)
        else:
            sleep_until(wall_of(t_ns))
        publishers[conn.id].publish(raw)
        count += 1
    return count, '; '.join(problems) or None


# -- start ----------------------------------------------------------------------------------------
def wait_for_subscribers(node, awaited, timeout):
    """
    Spin until each (publisher, count) has ``count`` subscriptions or ``timeout`` passes.

    Returns the topics still short, as 'TOPIC (k of N)'.
    """
    def short():
        return [f'{p.topic_name} ({p.get_subscription_count()} of {n})' for p, n in awaited
                if p.get_subscription_count() < n]

    deadline = time.monotonic() + timeout
    while (missing := short()) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.02)
    return missing


def awaited_publishers(args, publishers, clock):
    """Pair each publisher gating the start with its count; KeyError names an unknown topic."""
    if not args.wait_for:
        return [(p, args.subscribers) for p in publishers.values()]
    by_topic = {p.topic_name: p for p in publishers.values()}
    if clock:
        by_topic[CLOCK_TOPIC] = clock.pub
    unknown = sorted(set(args.wait_for) - set(by_topic))
    if unknown:
        raise KeyError(f'--wait-for topic(s) {unknown} not replayed; replayed: {sorted(by_topic)}')
    return [(by_topic[t], n or args.subscribers) for t, n in args.wait_for.items()]


class _Refused(Exception):
    """The replay cannot start: the message for stderr and the exit status."""

    def __init__(self, message, status=2):
        super().__init__(message)
        self.status = status


def open_bag(node, args):
    """
    Open the bag and pick the connections to replay: (reader, [(connection, message class)]).

    A topic that cannot be published (message type not installed, invalid
    name) is skipped with a warning.  Raises _Refused for a bag that does not
    open, topics it does not have, or nothing left to replay.
    """
    bag = printable(args.bag)
    special = [f for f in _files(args.bag) if not stat.S_ISREG(os.stat(f).st_mode)]
    if special:  # a FIFO would block the open for ever, a device read without end
        raise _Refused(f'cannot open bag {bag}: {printable(special[0])} is not a regular file')
    try:   # whatever a damaged bag makes rosbags raise (UnicodeDecodeError, MemoryError, ...)
        reader = Reader(args.bag)
        reader.open()
    except Exception as exc:
        raise _Refused(f'cannot open bag {bag}: {type(exc).__name__}: {printable(exc)}') from None
    try:
        return reader, _replayable(node, args, reader.connections, bag)
    except BaseException:
        reader.close()
        raise


def _files(path):
    """Return the bag's files: ``path`` itself, or what its folder holds (folders left out)."""
    if not os.path.isdir(path):
        return [path] if os.path.exists(path) else []
    inside = (os.path.join(path, name) for name in sorted(os.listdir(path)))
    return [f for f in inside if os.path.exists(f) and not os.path.isdir(f)]  # links that lead


def publishable_class(conn):
    """Return the message class to publish ``conn`` with; LookupError says why there is none."""
    if not (isinstance(conn.topic, str) and isinstance(conn.msgtype, str)):
        raise LookupError('topic name and type are not text')
    try:
        validate_topic_name(conn.topic)
    except NameValidationException as exc:
        raise LookupError(str(exc)) from None
    return msg_class(conn.msgtype)


def _replayable(node, args, connections, bag):
    """Return [(connection, message class)] to replay, checked as open_bag says."""
    if any(type(c.msgcount) is not int or c.msgcount < 0 for c in connections):
        raise _Refused(f'cannot open bag {bag}: its message counts are not counts')
    topics = sorted(c.topic for c in connections)   # a list's repr escapes as printable() does
    unknown = sorted(set(args.topics or ()) - {c.topic for c in connections})
    if unknown:
        raise _Refused(f'topic(s) {unknown} not in bag {bag}; it has {topics}')
    replayed = []
    for conn in connections:
        if args.topics and conn.topic not in args.topics:
            continue
        try:
            replayed.append((conn, publishable_class(conn)))
        except LookupError as exc:
            node.get_logger().warning(f'skipping {printable(conn.topic)} '
                                      f'({printable(conn.msgtype)}): {printable(exc)}')
    if not replayed:
        raise _Refused(f'nothing to replay from bag {bag}: no publishable topic among {topics}')
    if not sum(c.msgcount for c, _ in replayed):
        raise _Refused(f'nothing to replay from bag {bag}: it lists no messages on '
                       f'{sorted(c.topic for c, _ in replayed)}')
    return replayed


def gate_start(node, args, awaited):
    """Wait for the subscriptions the start needs; _Refused when --wait-for's are not there."""
    if args.wait_subscribers <= 0:
        return
    missing = wait_for_subscribers(node, awaited, args.wait_subscribers)
    if not missing:
        return
    short = f'too few subscriptions after {args.wait_subscribers} s: {", ".join(missing)}'
    if args.wait_for:
        raise _Refused(f'{short}; nothing replayed', EXIT_NO_SUBSCRIBERS)
    node.get_logger().warning(f'{short}; replaying anyway')


def play(node, args, reader, replayed):
    """
    Create the publishers, gate the start, then send the bag, again with --loop.

    Returns (messages published, messages lost, damaged): a pass that could
    not read every message the bag lists ends the replay, --loop or not.
    """
    connections = [c for c, _ in replayed]
    publishers = {c.id: node.create_publisher(cls, c.topic,
                                              connection_qos(node, c, args.qos_depth))
                  for c, cls in replayed}
    clock = BagClock(node, args.clock, args.rate, args.qos_depth) if args.clock else None
    try:
        awaited = awaited_publishers(args, publishers, clock)
    except KeyError as exc:
        raise _Refused(exc.args[0]) from None
    gate_start(node, args, awaited)
    say(f'READY bag_replay {printable(args.bag)} topics={sorted(c.topic for c in connections)} '
        f'rate={args.rate} clock={args.clock or "off"}')
    listed = sum(c.msgcount for c in connections)   # the bag's own count of one pass
    total, lead = 0, CLOCK_LEAD
    while True:
        count, problem = replay(reader, connections, publishers, args.rate, clock, lead)
        total, lead, lost = total + count, 0.0, max(0, listed - count)
        if lost or problem:
            node.get_logger().warning(
                f'{lost} of the {listed} messages on the replayed topics could not be read from '
                f'bag {printable(args.bag)} ({problem or "it ended early"}); replay stopped')
            break
        if not args.loop:
            break
    for pub in publishers.values():   # reliable delivery of the tail before they go away
        pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
    return total, lost, bool(lost or problem)


def say(line: str) -> None:
    """
    Print a status line on stdout; a reader gone (a closed pipe, a full disk) stops no replay.

    Its lines then go nowhere, the interpreter's flush at exit included.
    """
    try:
        print(line, flush=True)
    except OSError:  # BrokenPipeError, ENOSPC
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def main(argv=None):
    argv = sys.argv if argv is None else argv
    try:
        args = parse_args(remove_ros_args(argv)[1:])
        # SIGINT and SIGTERM end the replay as a KeyboardInterrupt in this thread alone.
        # rclpy's handlers would shut the context down from their own thread: SIGTERM then went
        # unnoticed by a replay asleep until its next message, and a publish caught in between
        # raised "context is invalid" with the interrupt still pending (exit -2 under load)
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RosArgumentsError as exc:
        return refused(exc)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    node = reader = None
    try:
        node = rclpy.create_node('bag_replay')
        reader, replayed = open_bag(node, args)
        total, lost, damaged = play(node, args, reader, replayed)
        say(f'DONE {total} messages' + (f', {lost} unreadable' if damaged else ''))
        return EXIT_DAMAGED if damaged else 0
    except _Refused as exc:
        print(f'error: {exc}', file=sys.stderr, flush=True)
        return exc.status
    except KeyboardInterrupt:
        return 0
    finally:
        # a second signal (timeout(1) forwarding one, a user pressing Ctrl-C again) must not
        # break off the cleanup with a traceback, nor one while they are being ignored
        while True:
            try:
                for sig in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(sig, signal.SIG_IGN)
                break
            except KeyboardInterrupt:
                continue
        if reader is not None:
            reader.close()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
