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
DTW benchmark (issue 5): the vectorized slope-constrained DTW against a naive pure-Python DTW.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_dtw.py [--repeats 20] [--seed 0]

Inputs: gripper speed profiles (m/s) of one pick-and-place motion performed
with different planted time warps (preprocess.recordings.warped_family,
warp +-0.3), 3 s sampled at 500 or 1000 samples.

Cases, both timed for preprocess.dtw.dtw (min and median of ``repeats``
runs) and for ``naive_dtw`` below (the same recursion, moves and costs as
nested Python loops over the cells, min of 1-3 runs), in the same process:
  2 x 500:   one demo onto a reference.
  10 x 1000: nine demos onto the median-duration reference (all 1000 samples
             here, so demo 0), i.e. nine 1000 x 1000 alignments.
Every naive result is checked against the vectorized one (same path, same cost).
Target: 2 x 500 in <= 50 ms.
"""

import argparse
import math
from pathlib import Path
import statistics
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros.core.preprocess import dtw  # noqa: E402
from tp_promp_ros.core.preprocess import gripper_speed  # noqa: E402
from tp_promp_ros.core.preprocess.dtw import MOVES  # noqa: E402
from tp_promp_ros.datasets.recordings import warped_family  # noqa: E402

TARGET_S = 0.050


def naive_dtw(reference, speed):
    """Pure-Python DTW: same recursion as preprocess.dtw.dtw, one cell at a time; (path, cost)."""
    ref, v = [float(a) for a in reference], [float(b) for b in speed]
    n, m = len(ref), len(v)

    def v_at(x):  # linear interpolation of v at fractional index x
        k = min(max(int(math.floor(x)), 0), m - 2)
        f = min(max(x - k, 0.0), 1.0)
        return v[k] + f * (v[k + 1] - v[k])

    acc = [[math.inf] * m for _ in range(n)]
    choice = [[0] * m for _ in range(n)]
    acc[0][0] = 0.0
    for i in range(1, n):
        for j in range(m):
            best, pick = math.inf, 0
            for code, (di, dj) in enumerate(MOVES):
                if i - di < 0 or j - dj < 0:
                    continue
                r = dj / di
                c = acc[i - di][j - dj]
                for k in range(di):
                    c += abs(ref[i - k] - r * v_at(j - k * r))
                if c < best:
                    best, pick = c, code
            acc[i][j], choice[i][j] = best, pick
    path = [(n - 1, m - 1)]
    i, j = n - 1, m - 1
    while i > 0:
        di, dj = MOVES[choice[i][j]]
        i, j = i - di, j - dj
        path.append((i, j))
    return path[::-1], acc[n - 1][m - 1] / (n - 1)


def speeds(n_demos, n_samples, seed):
    family = warped_family(n_demos, n_samples, seed, warp=0.3, dt=3.0 / (n_samples - 1))
    return [gripper_speed(w.demo.times, w.demo.states) for w in family]


def timed(fn, repeats):
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times), result


def check(vectorized, naive):
    for w, (path, cost) in zip(vectorized, naive):
        if not (np.array_equal(w.path, np.array(path))
                and math.isclose(w.cost, cost, rel_tol=1e-9)):
            raise SystemExit('naive and vectorized DTW disagree')


def main():
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    ap.add_argument('--repeats', type=int, default=20,
                    help='timed runs of the vectorized DTW (default 20)')
    ap.add_argument('--seed', type=int, default=0, help='seed of the planted warps (default 0)')
    args = ap.parse_args()

    print('# DTW benchmark: vectorized (preprocess.dtw) vs naive pure-Python, same process, '
          'OPENBLAS_NUM_THREADS=1 recommended')
    print()
    print(
        '| case | vectorized min [ms] | vectorized median [ms] | naive [s] | speed-up (min/min) |')
    print('|---|---:|---:|---:|---:|')
    results = {}
    for label, n_demos, n_samples, naive_runs in (('2 x 500', 2, 500, 3), ('10 x 1000', 10, 1000,
                                                                           1)):
        v = speeds(n_demos, n_samples, args.seed)
        ref, others = v[0], v[1:]
        vec_min, vec_med, vec = timed(lambda: [dtw(ref, o) for o in others], args.repeats)
        naive_min, _, naive = timed(lambda: [naive_dtw(ref, o) for o in others], naive_runs)
        check(vec, naive)
        results[label] = vec_min
        print(
            f'| {label} | {vec_min * 1e3:.1f} | {vec_med * 1e3:.1f} | {naive_min:.2f} | '
            f'{naive_min / vec_min:.0f}x |'
        )
    print()
    verdict = 'PASS' if results['2 x 500'] <= TARGET_S else 'MISS'
    print(f'2 x 500 target <= {TARGET_S * 1e3:.0f} ms (min of {args.repeats}): {verdict}; '
          f'naive and vectorized paths and costs identical')


if __name__ == '__main__':
    main()
