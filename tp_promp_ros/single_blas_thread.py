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
Import first in an entry point: one BLAS thread unless OPENBLAS_NUM_THREADS says otherwise.

The core's matrices are small (a few hundred weights): a multithreaded BLAS
only adds wake-up stalls next to the other processes of a robot cell (measured
on a loaded 2-core machine: conditioning 0.37 ms with one thread, 8 ms with
two; an EM fit 0.17 s against 0.34 s).  It must run before numpy loads.
"""

import os

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
