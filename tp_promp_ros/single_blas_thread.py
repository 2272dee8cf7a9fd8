"""Import first in an entry point: one BLAS thread unless OPENBLAS_NUM_THREADS says otherwise.

The core's matrices are small (a few hundred weights): a multithreaded BLAS
only adds wake-up stalls next to the other processes of a robot cell (measured
on a loaded 2-core machine: conditioning 0.37 ms with one thread, 8 ms with
two; an EM fit 0.17 s against 0.34 s).  It must run before numpy loads.
"""

import os

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
