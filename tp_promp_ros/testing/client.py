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
Talking to the nodes from another rclpy process, with every wait bounded.

Used by the pipeline demo, the latency benchmark and the integration tests.
"""

import time

from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: QoS of a service client: reliable and keep-all, so neither a request waiting for its
#: acknowledgement nor a reply waiting to be taken is dropped, however many calls are in flight.
#: rclpy's default keeps the last 10 of each: a burst of 100 ~/condition calls got 64 answers.
CLIENT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: A call unanswered this long (s) is sent again, if resending is safe.  wait_for_service sees the
#: server before the server has matched the client's reply reader; DDS drops a reply to a reader
#: not matched yet (73-88 of 100 calls made right after wait_for_service were answered).
RESEND_S = 0.5


def latched_reader(depth=10):
    """
    Return the QoS of a collector on a latched (transient-local) output.

    A volatile reader gets only what the writer sends after the *writer* has discovered it;
    this end may see the writer first, and a message published in between was lost to it (a
    CI timeout). Transient local hands the writer's last message over at that match;
    ``depth`` keeps a burst between two spins.
    """
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def spin_until(node, predicate, timeout, what='condition'):
    """
    Spin ``node`` until ``predicate()`` is true.

    TimeoutError naming ``what`` after ``timeout`` seconds.
    """
    deadline = time.monotonic() + timeout
    while not predicate():
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError(f'{what} not reached within {timeout} s')
        rclpy.spin_once(node, timeout_sec=min(left, 0.05))


def spin_for(node, seconds):
    """Keep processing callbacks for ``seconds`` (to check that nothing more arrives)."""
    deadline = time.monotonic() + seconds
    while (left := deadline - time.monotonic()) > 0:
        rclpy.spin_once(node, timeout_sec=min(left, 0.05))


def wait_matched(node, publisher, timeout=10.0, count=1):
    """Until ``publisher`` has ``count`` subscriptions (messages sent earlier would be lost)."""
    spin_until(node, lambda: publisher.get_subscription_count() >= count, timeout,
               f'a subscriber on {publisher.topic_name}')


class Collector:
    """Subscribe to a topic and keep every message, with the monotonic time it arrived."""

    def __init__(self, node, msg_type, topic, qos=10):
        self.node = node
        self.messages = []
        self.arrivals = []
        self.sub = node.create_subscription(msg_type, topic, self._on_msg, qos)

    def _on_msg(self, msg):
        self.arrivals.append(time.monotonic())
        self.messages.append(msg)

    def wait_publisher(self, timeout=10.0):
        spin_until(self.node, lambda: self.sub.get_publisher_count() > 0, timeout,
                   f'a publisher on {self.sub.topic_name}')

    def wait(self, count=1, timeout=10.0):
        """Until ``count`` messages in total have arrived; the last one."""
        spin_until(self.node, lambda: len(self.messages) >= count, timeout,
                   f'{count} message(s) on {self.sub.topic_name} (got {len(self.messages)})')
        return self.messages[-1]

    def clear(self):
        self.messages.clear()
        self.arrivals.clear()


class ServiceCaller:
    """
    A service client, there once made: calls that must follow an event closely.

    Its discovery (``wait_for_service``, and the server's match of its reply reader, which
    takes longer under load) happens before the event, not between the event and the call:
    a predictor's poses can go stale meanwhile.  TimeoutError if the service is not there
    within ``timeout`` s.  A context manager; the client is destroyed on exit.
    """

    def __init__(self, node, srv_type, name, timeout=10.0):
        self.node, self.name = node, name
        self.client = node.create_client(srv_type, name, qos_profile=CLIENT_QOS)
        if not self.client.wait_for_service(timeout_sec=timeout):
            node.destroy_client(self.client)
            raise TimeoutError(f'service {name} not available within {timeout} s')

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.node.destroy_client(self.client)

    def __call__(self, request, timeout=10.0, idempotent=False):
        """
        Return the response; TimeoutError if none comes within ``timeout`` s.

        An ``idempotent`` call (one that may safely run twice: a query, a plan, a
        predictor's ~/reload of the same file) is sent again every RESEND_S
        seconds until answered, which also covers a reply lost right after
        wait_for_service (the server drops it when it has not matched this
        client's reply reader within Fast DDS's 100 ms: seen under load).
        """
        deadline = time.monotonic() + timeout
        futures, sent = [self.client.call_async(request)], time.monotonic()
        while not any(f.done() for f in futures):
            now = time.monotonic()
            if now >= deadline:
                raise TimeoutError(f'service {self.name} did not answer within {timeout} s')
            if idempotent and now >= sent + RESEND_S:
                futures.append(self.client.call_async(request))
                sent = now
            rclpy.spin_once(self.node, timeout_sec=min(deadline - now, 0.05))
        return next(f for f in futures if f.done()).result()


def call(node, srv_type, name, request, timeout=10.0, idempotent=False):
    """Call a service once with a client of its own and return the response (ServiceCaller)."""
    with ServiceCaller(node, srv_type, name, timeout) as caller:
        return caller(request, timeout, idempotent)


def set_parameters(node, node_name, **values):
    """
    Set parameters of ``node_name`` one by one, as ``ros2 param set`` does; the results.

    Each result says whether the value was taken, and if not why.
    """
    request = SetParameters.Request(
        parameters=[Parameter(n, value=v).to_parameter_msg() for n, v in values.items()]
    )
    return call(node, SetParameters, f'{node_name}/set_parameters', request).results
