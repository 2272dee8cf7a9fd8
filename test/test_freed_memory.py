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

"""freed_memory: an update's arrays reuse the pages of the last one's (issue 21)."""

import os
import subprocess
import sys

import pytest

#: Page faults (minor: pages the kernel maps and zeroes) of 20 updates' worth of arrays like
#: the likelihood's, eight of 1.6 MB each, after two to warm up.
FAULTS = """
import resource, subprocess, sys
import numpy as np
from tp_promp_ros.freed_memory import keep_freed_memory
assert sys.argv[1] == 'plain' or keep_freed_memory()
if sys.argv[1] == 'child':  # a process started by a keeping one, as a validation worker
    sys.exit(subprocess.run([sys.executable, '-c', sys.argv[2], 'plain']).returncode)
def update():
    arrays = [np.ones((41, 2, 49, 49)) for _ in range(8)]
    return sum(float(a[-1, -1, -1, -1]) for a in arrays)
update(), update()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    update()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def faults(mode):
    # glibc's defaults to start from: this process may keep its freed memory (a test imported
    # tp_promp_ros.nodes) and would pass that on
    env = {k: v for k, v in os.environ.items() if not k.startswith('MALLOC_')}
    run = subprocess.run([sys.executable, '-c', FAULTS, mode, FAULTS], capture_output=True,
                         text=True, timeout=60, env=env)
    assert run.returncode == 0, run.stderr
    return int(run.stdout)


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='glibc malloc')
def test_kept_memory_spares_the_page_faults_of_each_update():
    plain, kept, child = faults('plain'), faults('kept'), faults('child')
    # 20 x 8 x 1.6 MB in 4 kB pages: ~63000 faults when every block goes back to the kernel
    assert plain > 10_000 and kept < plain / 20 and child < plain / 20, (plain, kept, child)
