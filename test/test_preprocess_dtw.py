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
DTW onto a reference.

Optimality, slope constraint, planted warps recovered, alignment of demos.
"""

import itertools
import time

import numpy as np
import pytest

from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.errors import DemoError, TPProMPError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.preprocess import (align, dtw, gripper_speed, median_reference, resample,
                                          time_normalization)
from tp_promp_ros.core.preprocess.dtw import MOVES, warp_cost
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.recordings import warped_family


def exhaustive(reference, speed):
    """(cost, path) of the best path over every sequence of MOVES from (0, 0) to (N-1, M-1)."""
    n, m = len(reference), len(speed)
    best = (np.inf, None)
    stack = [[(0, 0)]]
    while stack:
        path = stack.pop()
        i, j = path[-1]
        if (i, j) == (n - 1, m - 1):
            p = np.array(path)
            cost = warp_cost(reference, speed, np.interp(np.arange(n), p[:, 0], p[:, 1]))
            best = min(best, (cost, path), key=lambda b: b[0])
        stack.extend(path + [(i + di, j + dj)] for di, dj in MOVES if i + di < n and j + dj < m)
    return best


def speeds(family):
    return [gripper_speed(w.demo.times, w.demo.states) for w in family]


def test_dtw_is_the_optimum_over_all_slope_constrained_paths():
    rng = np.random.default_rng(0)
    for n, m in [(7, 9), (9, 7), (8, 8), (6, 11), (11, 6), (10, 13)]:
        a, b = rng.uniform(0.0, 0.3, n), rng.uniform(0.0, 0.3, m)
        warp = dtw(a, b)
        cost, path = exhaustive(a, b)
        assert warp.cost == pytest.approx(cost, rel=1e-12)
        np.testing.assert_array_equal(warp.path, path)
        assert warp.cost == pytest.approx(warp_cost(a, b, warp.index), rel=1e-12)


def test_warp_never_violates_the_slope_constraint():
    rng = np.random.default_rng(1)
    for n, m in [(40, 40), (40, 75), (75, 40), (50, 26), (26, 50), (100, 61)]:
        warp = dtw(rng.uniform(0.0, 0.3, n), rng.uniform(0.0, 0.3, m))
        steps = np.diff(warp.path, axis=0)
        assert {tuple(s) for s in steps} <= set(MOVES)
        assert warp.path[0].tolist() == [0, 0] and warp.path[-1].tolist() == [n - 1, m - 1]
        slopes = np.diff(warp.index)
        assert slopes.min() >= 0.5 - 1e-12 and slopes.max() <= 2.0 + 1e-12
    with pytest.raises(TPProMPError, match='within a factor 2'):
        dtw(np.ones(40), np.ones(80))


def test_planted_time_warp_recovered():
    # One motion, six timings (warp +-0.3): DTW's match of every reference sample against the
    # truth.
    for n in (40, 100):
        family = warped_family(6, n, seed=3, warp=0.3)
        v = speeds(family)
        dtw_err, linear_err = [], []
        for w, vk in zip(family[1:], v[1:]):
            truth = np.interp(family[0].progress, w.progress, np.arange(n))
            dtw_err.append(np.abs(dtw(v[0], vk).index - truth))
            linear_err.append(np.abs(time_normalization(v[0], vk).index - truth))
        mean_dtw, mean_linear = np.mean(dtw_err), np.mean(linear_err)
        assert mean_dtw < max(0.6, 0.01 * n)  # on average sub-sample, and < 1 % of a long duration
        assert mean_dtw < 0.5 * mean_linear              # less than half the error of no warping
        assert np.max(dtw_err) < 0.06 * n


def test_dtw_of_a_profile_onto_itself_is_the_identity():
    v = speeds(warped_family(1, 60, seed=4))[0]
    warp = dtw(v, v)
    np.testing.assert_array_equal(warp.index, np.arange(60))
    assert warp.cost == 0.0


def test_vectorized_dtw_is_fast():
    # Two 500-sample demos; the budget is 50 ms (bench/bench_dtw.py), asserted loosely on a shared
    # machine.
    a, b = speeds(warped_family(2, 500, seed=5))
    best = min(_timed(lambda: dtw(a, b)) for _ in range(3))
    assert best < 0.25


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _demo(name, n, dt=0.08):
    w = warped_family(1, n, dt=dt)[0]
    return Demo(w.demo.times, w.demo.states, {'object_a': RigidTransform(b=[0.5, 0.0, 0.0])}, name)


def test_median_duration_demo_is_the_reference():
    demos = [_demo('a', 40), _demo('b', 30), _demo('c', 45), _demo('d', 35), _demo('e', 50)]
    assert median_reference(demos) == 0


def test_reference_ties_go_to_the_demo_the_others_warp_onto_best_whatever_the_order():
    # durations 2.32, 3.52, 2.72, 3.92 s, median 3.12 s: 'c' and 'd' tie at 0.4 s, as the two
    # middle ones of an even number always do: one of them, the same in all 24 orders
    demos = [_demo('b', 30), _demo('c', 45), _demo('d', 35), _demo('e', 50)]
    chosen = {order[median_reference(order)].name for order in itertools.permutations(demos)}
    assert len(chosen) == 1 and chosen <= {'c', 'd'}, chosen
    # equal durations, the same motion 1.0x, 1.1x and 1.3x as long: speeds that no warp
    # matches; the middle one is the cheapest to warp the others onto, in every order
    base = _demo('base', 40)
    scaled = [
        Demo(base.times, base.states[0] + k * (base.states - base.states[0]), base.frames, name)
        for name, k in (('short', 1.0), ('middle', 1.1), ('long', 1.3))
    ]
    for method in ('dtw', 'normalize'):
        for order in itertools.permutations(scaled):
            assert order[median_reference(order, method)].name == 'middle', method


def test_reference_ties_dtw_cannot_join_everything_to_go_by_content_whatever_the_order():
    # 10, 19, 20 and 43 samples: 'n19' and 'n20' tie for the median; DTW joins 'short' to
    # 'n19' (9 steps onto 18) but not to 'n20' (onto 19), and 'long' (42 steps) to neither:
    # 'n19' leaves out one demo, 'n20' two
    demos = [_demo('short', 10), _demo('n19', 19), _demo('n20', 20), _demo('long', 43)]
    for order in itertools.permutations(demos):
        assert order[median_reference(order)].name == 'n19'
    # 5, 19, 20 and 80 samples: both leave out 'tiny' and 'huge'; the cost of the one they join
    # settles it, in every order
    demos = [_demo('tiny', 5), _demo('n19', 19), _demo('n20', 20), _demo('huge', 80)]
    cost = {
        name: dtw(*[gripper_speed(d.times, d.states[:, :3]) for d in pair]).cost
        for name, pair in (('n19', demos[1:3]), ('n20', demos[2:0:-1]))
    }
    best = min(cost, key=cost.get)
    assert cost['n19'] != cost['n20']
    for order in itertools.permutations(demos):
        assert order[median_reference(order)].name == best


def test_of_demos_dtw_cannot_join_the_one_needing_the_steepest_slope_is_named():
    # onto 'ref' (20 samples, 19 steps): 'short' needs a slope of 19 / 9, 'long' 42 / 19
    demos = [_demo('short', 10), _demo('ref', 20), _demo('long', 43)]
    for order in itertools.permutations(demos):
        ref = [d.name for d in order].index('ref')
        with pytest.raises(DemoError, match=r"^demo 'long', field 'times': 43 samples"):
            align(order, reference=ref)


def test_align_puts_every_demo_on_the_reference_timing():
    family = warped_family(5, [40, 45, 35, 50, 42], seed=6, warp=0.3)
    demos = [w.demo for w in family]
    for method in ('dtw', 'normalize'):
        result = align(demos, method)
        ref = result.reference
        assert ref == 4 and result.method == method  # 42 samples: the median duration
        for d, aligned, warp in zip(demos, result.demos, result.warps):
            np.testing.assert_array_equal(aligned.times, np.arange(42) * 0.08)
            assert aligned.name == d.name and aligned.frames == d.frames
            np.testing.assert_allclose(
                aligned.states[[0, -1]], d.states[[0, -1]], atol=1e-12
            )  # ends kept
        assert result.warps[ref].cost == 0.0
    # DTW brings the realigned progress closer to the reference's than time normalization does.
    errors = {}
    for method in ('dtw', 'normalize'):
        result = align(demos, method)
        errors[method] = np.mean([np.abs(np.interp(w.index, np.arange(len(f.progress)), f.progress)
                                         - family[4].progress).mean()
                                  for f, w in zip(family, result.warps)])
    assert errors['dtw'] < 0.5 * errors['normalize']


def test_aligned_demos_keep_their_recorded_durations_for_the_duration_prior():
    family = warped_family(5, [40, 45, 35, 50, 42], seed=6, warp=0.3)
    demos = [w.demo for w in family]
    recorded = [d.duration for d in demos]  # 3.12 .. 3.92 s
    for method in ('dtw', 'normalize'):
        aligned = align(demos, method).demos
        # on the reference's timing every demo lasts its 3.28 s, and remembers its own
        assert [d.duration for d in aligned] == [aligned[0].duration] * 5
        assert [d.recorded_duration for d in aligned] == recorded
        # aligned again (onto another reference): still the duration as recorded
        again = align(aligned[:3] + [demos[3], demos[4]], method, reference=3).demos
        assert [d.as_recorded_duration for d in again] == recorded
        # the prior of an observed motion's duration (eq. O1): the recorded ones
        assert TPProMP.fit(aligned).summary['durations_s'] == recorded
    assert demos[0].recorded_duration is None and demos[0].as_recorded_duration == recorded[0]
    with pytest.raises(DemoError, match=r"demo 'x', field 'recorded_duration': not finite: nan"):
        Demo(demos[0].times, demos[0].states, name='x', recorded_duration=float('nan'))


def test_align_keeps_quaternions_unit_and_rejects_what_it_cannot_align():
    def turning(name, n, w):                              # 1 rad about y over the motion
        angle = np.linspace(0.0, 1.0, n)
        quat = np.stack([0 * angle, np.sin(angle / 2), 0 * angle, np.cos(angle / 2)], axis=1)
        return Demo(w.demo.times, np.hstack([w.demo.states, quat]), {}, name)

    w = warped_family(2, [40, 45], seed=7)
    a, b = turning('a', 40, w[0]), turning('b', 45, w[1])
    for d in align([a, b]).demos:
        np.testing.assert_allclose(np.linalg.norm(d.states[:, 3:], axis=1), 1.0, atol=1e-12)
    slow = _demo('slow', 100)
    with pytest.raises(
        DemoError, match=r"demo 'slow', field 'times'.*cannot be aligned onto the reference 'a'"
    ):
        align([a, _demo('c', 41), slow], reference=0)
    coarse = _demo('coarse', 40, dt=0.1)
    with pytest.raises(
        DemoError, match=r"demo 'coarse', field 'times': time step 0.1 s.*resample first"
    ):
        align([a, coarse], reference=0)
    assert len(align([a, coarse], 'normalize').demos) == 2            # no common step needed
    with pytest.raises(TPProMPError, match='alignment method'):
        align([a, b], 'warp')
    with pytest.raises(TPProMPError, match='reference index 5'):
        align([a, b], reference=5)
    uneven = Demo(np.cumsum(np.full(40, 0.08) + np.linspace(0, 0.01, 40)), a.states, {}, 'uneven')
    with pytest.raises(DemoError, match="demo 'uneven'.*resample first"):
        align([a, uneven])
    assert len(align([a, resample(uneven)], reference=0).demos) == 2


def test_dtw_takes_demos_resampled_over_their_whole_spans_and_rejects_another_step():
    """
    Demos resampled over their whole spans align; another step is rejected.

    Resampled to 0.08 s over their own spans (2.03, 2.47 and 3.01 s: steps of 0.0812, 0.0797 and
    0.0803 s), three demos align onto one another, each ending at its own last sample; a demo
    sampled every 0.09 s is no span rounded to whole 0.08 s steps.
    """
    demos = []
    for name, duration in (('a', 2.03), ('b', 2.47), ('c', 3.01)):
        n = 200
        t = np.linspace(0.0, duration, n)
        s = 0.5 - 0.5 * np.cos(np.pi * t / duration)  # rest to rest along a 0.3 m line
        demos.append(resample(Demo(t, np.stack([0.3 * s, 0 * s, 0 * s], axis=1), {}, name)))
    assert [len(d.times) for d in demos] == [26, 32, 39]
    result = align(demos)
    assert result.reference == 1
    for d, original in zip(result.demos, demos):
        np.testing.assert_allclose(
            d.states[[0, -1]], original.states[[0, -1]], atol=1e-9
        )  # ends matched
    coarse = _demo('coarse', 26, dt=0.09)
    with pytest.raises(
        DemoError, match=r"demo 'coarse', field 'times': time step 0.09 s is not the reference 'b'"
    ):
        align(demos + [coarse], reference=1)
