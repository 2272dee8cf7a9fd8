"""Shared fixtures for the ROS tests: one DDS domain per xdist worker, rclpy in-process, node processes.

Node processes come from :func:`tp_promp_ros.nodes.launch.start_node`; every
one started here is stopped (SIGINT, then SIGKILL) when its test or module
ends, and a session reaper kills any survivor even when a timeout cut the
cleanup short.  rclpy is imported lazily, so the ROS-free tests never load it.
"""

import os
import uuid
from contextlib import contextmanager
from pathlib import Path

import pytest

from tp_promp_ros.nodes.launch import start_node

REPO = Path(__file__).resolve().parents[1]
_PROCS = []


def pytest_configure(config):
    """Runs in every xdist worker too, before any DDS participant exists."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_LOG_DIR', str(REPO / '.ros_log'))
    worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:])
    os.environ['ROS_DOMAIN_ID'] = str(int(os.environ.get('ROS_TEST_DOMAIN_BASE', '40')) + worker)


@pytest.fixture(scope='session')
def ros():
    import rclpy
    rclpy.init()                 # exactly once per process
    yield rclpy
    rclpy.try_shutdown()


def _make_node(rclpy):
    n = rclpy.create_node('test_' + uuid.uuid4().hex[:8])
    n.create_timer(0.1, lambda: None)   # wakes the executor so pytest-timeout can interrupt spin()
    return n


@pytest.fixture
def node(ros):
    n = _make_node(ros)
    yield n
    n.destroy_node()


@pytest.fixture(scope='module')
def module_node(ros):
    n = _make_node(ros)
    yield n
    n.destroy_node()


@contextmanager
def ros_process(args, ready='^READY', timeout=60.0, **kwargs):
    """A node process, ready; stopped on exit.  ``with launch([...]) as proc:``."""
    proc, _ = start_node(args, ready, timeout, **kwargs)
    _PROCS.append(proc)
    try:
        yield proc
    finally:
        proc.stop()


@pytest.fixture(scope='session')
def launch():
    return ros_process


@pytest.fixture(scope='session', autouse=True)
def _reap():
    yield
    for p in _PROCS:
        p.kill()
