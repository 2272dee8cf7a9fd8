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
Shared fixtures for the ROS tests: a DDS domain of their own, rclpy in-process, node processes.

Domains: each test session claims a block of DOMAIN_BLOCK domain ids (a lock
file per block in the temp dir, held for the session), so test runs started
at the same time on one machine (other checkouts, CI jobs) never see each
other's nodes; each xdist worker takes the next id of its session's block.
ROS_TEST_DOMAIN_BASE set by hand overrides the claim.

Node processes come from :func:`tp_promp_ros.testing.launch.start_node`; every
one started here is stopped (SIGINT, then SIGKILL) when its test or module
ends, and a session reaper kills any survivor even when a timeout cut the
cleanup short.  rclpy is imported lazily, so the ROS-free tests never load it.
"""

from contextlib import contextmanager
import fcntl
import os
from pathlib import Path
import tempfile
import uuid

import pytest
# one BLAS thread, as `make test` sets it, for a bare `pytest` too; before numpy loads. Without
# it four workers of two OpenBLAS threads each on two cores took 4 min 12 s (2 min 25 s), and
# fold fits in worker processes (one thread) differed from this process's in the last bits
from tp_promp_ros import single_blas_thread  # noqa: F401,I100
from tp_promp_ros.testing.launch import start_node  # noqa: I100

REPO = Path(__file__).resolve().parents[1]
#: Domain ids per session (xdist workers gw0..gw7); blocks start at 1, 9, ..., 89 (ids up to 101
#: are valid).
DOMAIN_BLOCK = 8
_PROCS = []
_DOMAIN_LOCK = []


def _claim_domain_block():
    """
    Return the first domain block no other live session holds.

    Its lock stays held until this process exits.
    """
    for base in range(1, 102 - DOMAIN_BLOCK, DOMAIN_BLOCK):
        lock = open(Path(tempfile.gettempdir()) / f'tp_promp_ros_test_domains_{base}.lock', 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        _DOMAIN_LOCK.append(lock)
        return base
    raise RuntimeError('every ROS test domain block is in use; set ROS_TEST_DOMAIN_BASE')


def pytest_configure(config):
    """
    Run in the controller first (its environment passes to the xdist workers).

    Then in every worker.
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_LOG_DIR', str(REPO / '.ros_log'))
    if 'ROS_TEST_DOMAIN_BASE' not in os.environ:
        os.environ['ROS_TEST_DOMAIN_BASE'] = str(_claim_domain_block())
    worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:])
    os.environ['ROS_DOMAIN_ID'] = str(
        int(os.environ['ROS_TEST_DOMAIN_BASE']) + worker % DOMAIN_BLOCK)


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
    """Return a node process, ready; stopped on exit.  ``with launch([...]) as proc:``."""
    proc, _ = start_node(args, ready, timeout, **kwargs)
    _PROCS.append(proc)
    try:
        yield proc
    finally:
        proc.stop()


@pytest.fixture(scope='module')
def model(model_file):
    """Return the test module's ``model_file`` fixture, loaded."""
    from tp_promp_ros.core.model_file import load_model
    from tp_promp_ros.core.tppromp import TPProMP
    return load_model(model_file, TPProMP)


@pytest.fixture(scope='session')
def launch():
    return ros_process


@pytest.fixture(scope='session', autouse=True)
def _reap():
    yield
    for p in _PROCS:
        p.kill()
