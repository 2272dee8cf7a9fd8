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
A process's freed memory kept for its next allocations (:func:`keep_freed_memory`).

glibc's malloc hands a freed block of more than 128 kB back to the kernel (its own mapping,
or the heap's top trimmed), raising that threshold only as far as the largest block freed,
and every later block the kernel maps again comes back with its pages faulted in and zeroed
one by one.  An observed update (``TPProMP.observe``) allocates some 10 MB of short-lived
arrays per mode, the likelihood's (G, R, 3n + 1, 3n + 1) covariances and their Cholesky
factors (then 41 durations, 16 samples), so every update paid those page faults afresh: about half
of the likelihood's time (7.1 - 7.3 -> 3.2 - 3.7 ms p50 per update on bench/bench_observed.py's
pick-and-place recording).
With the thresholds fixed, blocks up to :data:`MMAP_THRESHOLD` come from the heap and up to
:data:`TRIM_THRESHOLD` of free memory stays there for the next update.  The same values go to
the environment (glibc's ``MALLOC_TRIM_THRESHOLD_``, ``MALLOC_MMAP_THRESHOLD_``, read when a
process starts), so the processes this one starts, the learner's validation workers, keep
theirs too.  Elsewhere than glibc (musl, macOS) nothing is changed.
"""

import ctypes
import os

#: mallopt's parameter numbers (glibc malloc.h).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
#: Blocks up to this many bytes come from the heap (glibc's own ceiling for its threshold).
MMAP_THRESHOLD = 32 * 2**20
#: Free bytes at the heap's top kept for reuse rather than handed back.
TRIM_THRESHOLD = 128 * 2**20


def keep_freed_memory() -> bool:
    """Fix glibc's malloc thresholds at the values above; return whether they were set."""
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's C library
    except (OSError, AttributeError):  # no mallopt: not glibc
        return False
    os.environ.setdefault('MALLOC_TRIM_THRESHOLD_', str(TRIM_THRESHOLD))
    os.environ.setdefault('MALLOC_MMAP_THRESHOLD_', str(MMAP_THRESHOLD))
    return bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD)
                and mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD))
