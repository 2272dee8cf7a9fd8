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

import rclpy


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


def call(node, srv_type, name, request, timeout=10.0):
    """
    Call a service and return the response.

    TimeoutError if it is not there or does not answer in time.
    """
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'service {name} not available within {timeout} s')
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
        if not future.done():
            raise TimeoutError(f'service {name} did not answer within {timeout} s')
        return future.result()
    finally:
        node.destroy_client(client)
