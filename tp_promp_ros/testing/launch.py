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
Start nodes as child processes and watch their output.

The stand-in for ``ros2 launch`` (not on PyPI).

Used by the integration tests, the pipeline demo and the latency benchmark.
Every wait has a deadline; :meth:`NodeProcess.stop` sends SIGINT to the
child's process group (clean rclpy shutdown) and SIGKILL if it does not exit.
No rclpy here: the parent needs none to supervise children.
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import threading
import time

#: Directory holding the tp_promp_ros and msg_adapters packages, put on the children's PYTHONPATH
#: so ``-m tp_promp_ros.nodes.<node>`` works from a source tree as well as from an install.
SOURCE_ROOT = str(Path(__file__).resolve().parents[2])


def child_env(extra=None):
    """
    Return the environment for a node process.

    Ours (ROS_DOMAIN_ID etc.), unbuffered, with the sources importable.
    """
    env = {**os.environ, 'PYTHONUNBUFFERED': '1', 'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
           'RCUTILS_COLORIZED_OUTPUT': '0'}
    env['PYTHONPATH'] = os.pathsep.join(p for p in (SOURCE_ROOT, env.get('PYTHONPATH')) if p)
    env.update(extra or {})
    return env


class NodeProcess:
    """
    A child process whose merged stdout/stderr lines are collected as they arrive.

    ``args`` follow the interpreter, e.g. ``['-m', 'tp_promp_ros.nodes.predictor_node',
    '--ros-args', ...]``;
    give ``executable`` to run something else (an installed entry point).
    """

    def __init__(self, args, executable=sys.executable, env=None, cwd=None):
        self.args = [executable, *args]
        self.lines = []
        self._cond = threading.Condition()
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, start_new_session=True, env=child_env(env),
                                     cwd=cwd)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line.rstrip('\n'))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    @property
    def output(self):
        with self._cond:
            return '\n'.join(self.lines)

    def mark(self):
        """Index of the next output line: pass it as ``since`` to only look at what comes after."""
        with self._cond:
            return len(self.lines)

    def wait_for(self, pattern, timeout=10.0, since=0):
        """
        Return the first output line from ``since`` on matching the regex ``pattern``.

        Raises TimeoutError (with the output so far) after ``timeout`` seconds,
        or at once if the process exits without printing it.
        """
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self._cond:
            i = since
            while True:
                for line in self.lines[i:]:
                    if rx.search(line):
                        return line
                i = len(self.lines)
                exited = self.proc.poll() is not None and not self._reader.is_alive()
                left = deadline - time.monotonic()
                if exited or left <= 0:
                    state = (f'exited with {self.proc.returncode}' if exited
                             else f'no match in {timeout} s')
                    raise TimeoutError(
                        f'{self.args[1:3]}: {pattern!r} not printed ({state}); output:\n' +
                        '\n'.join(self.lines[-40:]))
                self._cond.wait(min(left, 0.1))

    def lines_matching(self, pattern, since=0):
        rx = re.compile(pattern)
        with self._cond:
            return [line for line in self.lines[since:] if rx.search(line)]

    def alive(self):
        return self.proc.poll() is None

    def stop(self, timeout=5.0):
        """SIGINT to the process group, SIGKILL after ``timeout`` seconds; the exit status."""
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.kill()
            except ProcessLookupError:
                pass
        self.proc.wait()
        self._reader.join(timeout=1.0)
        return self.proc.returncode

    def kill(self):
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()


def start_node(args, ready='^READY', timeout=20.0, **kwargs):
    """
    Start a NodeProcess and wait for its ready line.

    (process, ready line).  Kills it if it never gets ready.
    """
    proc = NodeProcess(args, **kwargs)
    try:
        line = proc.wait_for(ready, timeout)
    except BaseException:
        proc.kill()
        raise
    return proc, line
