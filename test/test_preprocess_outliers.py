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

"""Iterative 3-sigma outlier removal on start and end points."""

import numpy as np
import pytest

from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.preprocess import remove_outliers
from tp_promp_ros.datasets.synthetic import pick_and_place


def shifted(demo, start=(0, 0, 0), end=(0, 0, 0), name=None):
    """Return the demo with its start and end moved (world, m), blended linearly in between."""
    w = np.linspace(0.0, 1.0, len(demo.times))[:, None]
    states = demo.states + (1 - w) * np.asarray(start) + w * np.asarray(end)
    return Demo(demo.times, states, demo.frames, name or demo.name)


def test_score_is_distance_over_the_others_rms_spread():
    frames = {}
    starts = [0.0, 0.01, 0.02, 0.5]
    demos = [
        Demo(np.arange(5.0), np.array([[x, 0, 0]] * 5), frames, f'd{k}')
        for k, x in enumerate(starts)
    ]
    result = remove_outliers(demos, frame='world')
    assert result.removed == ['d3'] and result.rounds == 2
    (o_start, o_end) = result.outliers
    assert (o_start.point, o_end.point) == ('start', 'end')
    # Others of d3: 0, 0.01, 0.02 -> mean 0.01, sigma = sqrt((0.01^2 + 0 + 0.01^2) / 2) = 0.01.
    assert o_start.deviation == pytest.approx(0.49) and o_start.sigma == pytest.approx(0.01)
    assert o_start.score == pytest.approx(49.0)
    assert 'start point 49.0 sigma' in o_start.reason and "frame 'world'" in o_start.reason


def test_injected_outliers_removed_and_no_clean_demo():
    clean = pick_and_place(12, seed=3)
    bad_start = shifted(clean[0], start=(0.0, 0.08, 0.0), name='bad_start')  # 8 cm off at the pick
    bad_end = shifted(clean[1], end=(0.0, 0.0, 0.07), name='bad_end')  # 7 cm off at the place
    demos = clean[2:] + [bad_start, bad_end]
    result = remove_outliers(demos)
    assert sorted(result.removed) == ['bad_end', 'bad_start']
    assert [d.name for d in result.kept] == [d.name for d in clean[2:]]
    by_demo = {o.demo: o for o in result.outliers}
    # The start is tightest in the pick object's frame, the end in the place object's.
    assert by_demo['bad_start'].point == 'start' and by_demo['bad_start'].frame == 'object_a'
    assert by_demo['bad_end'].point == 'end' and by_demo['bad_end'].frame == 'object_b'
    assert by_demo['bad_start'].score > 3 and by_demo['bad_end'].score > 3
    # Clean demos only: nothing removed, one round.
    result = remove_outliers(clean)
    assert result.removed == [] and result.rounds == 1 and len(result.kept) == 12


def test_removal_repeats_until_no_new_outlier():
    clean = pick_and_place(12, seed=4)
    huge = shifted(clean[0], start=(1.0, 0.0, 0.0), name='huge')
    moderate = shifted(clean[1], start=(0.0, 0.08, 0.0), name='moderate')
    result = remove_outliers(clean[2:] + [huge, moderate], frame='object_a')
    # Round 1: the huge one inflates the spread the moderate one is measured against.
    assert [(o.demo, o.round) for o in result.outliers] == [('huge', 1), ('moderate', 2)]
    assert result.rounds == 3 and len(result.kept) == 10


def test_including_the_demo_itself_cannot_flag_anything_in_small_sets():
    # Samuelson: of n points none is more than sqrt(n - 1) sample SDs from their mean; sqrt(7) < 3.
    clean = pick_and_place(7, seed=5)
    demos = clean + [shifted(clean[0], start=(2.0, 0.0, 0.0), name='far')]
    assert remove_outliers(demos, exclude_self=False).removed == []
    assert remove_outliers(demos).removed == ['far']


def test_bad_arguments():
    demos = pick_and_place(3, seed=6)
    with pytest.raises(TPProMPError, match='at least 3 demos'):
        remove_outliers(demos[:2])
    with pytest.raises(TPProMPError, match='n_sigma must be a positive'):
        remove_outliers(demos, n_sigma=0)
    odd = Demo(demos[0].times, demos[0].states, {'object_c': RigidTransform()}, 'odd')
    with pytest.raises(TPProMPError, match=r"frame 'object_a' is missing in demo\(s\) \['odd'\]"):
        remove_outliers(demos + [odd], frame='object_a')


def test_max_removed_caps_the_removal_and_reports_the_spared():
    clean = pick_and_place(14, seed=7)
    far = [
        shifted(clean[0], start=(0.0, 0.2, 0.0), name='far_0'),
        shifted(clean[1], start=(0.0, -0.3, 0.0), name='far_1'),
    ]
    demos = clean[2:] + far
    free = remove_outliers(demos)
    assert free.removed == ['far_1', 'far_0'] and free.spared == []  # far_1 masks far_0 in round 1
    capped = remove_outliers(demos, max_removed=1)
    assert capped.removed == ['far_1'] and len(capped.kept) == 13 and capped.rounds == 2
    # round 2 finds far_0 with the cap used up: reported, kept
    assert [(o.demo, o.round, o.point) for o in capped.spared] == [('far_0', 2, 'start')]
    assert capped.spared[0].score == pytest.approx(free.outliers[-1].score)
    none = remove_outliers(demos, max_removed=0)
    assert len(none.kept) == 14 and [o.demo for o in none.spared] == ['far_1'] and none.rounds == 1
    with pytest.raises(TPProMPError, match='max_removed must be >= 0'):
        remove_outliers(demos, max_removed=-1)
