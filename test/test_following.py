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

"""The scoring of a following predictor's remaining paths (evaluation/following.py)."""

import numpy as np
import pytest
from tp_promp_ros.evaluation.following import scored_updates

S = 10**9


def recording(n=21, duration=2.0):
    """Return sent (publish ns, stamp ns) and positions of a straight 1 m motion along x."""
    t = np.linspace(0.0, duration, n)
    sent = [(round((10 + s) * S), round((100 + s) * S)) for s in t]
    return sent, np.column_stack([t / duration, np.zeros(n), np.zeros(n)])


def path_from(phase, duration, start_ns, offset=0.0, n=30):
    """Return a remaining path from ``phase``: stamps (ns) and positions on the motion + offset."""
    z = np.linspace(phase, 1.0, n)
    stamps = start_ns + np.round((z - phase) * duration * S).astype(np.int64)
    return stamps, np.column_stack([z + offset, np.zeros(n), np.zeros(n)])


def test_each_path_is_scored_at_the_true_phase_when_it_starts():
    sent, truth = recording()
    static = np.column_stack([np.linspace(0, 1, 40) + 0.01, np.zeros(40), np.zeros(40)])
    # at 0.5 s (sample 5 sent then, phase 0.25): the exact rest; at 1.05 s (sample 10 sent
    # 0.05 s before, phase 0.5 + 0.025): 2 cm off and its phase estimated 0.075 late; at 2.5 s:
    # after the motion, left out
    paths = [path_from(0.25, 2.0, round(10.5 * S)), path_from(0.6, 2.0, round(11.05 * S), 0.02),
             path_from(1.0, 2.0, round(12.5 * S))]
    updates = scored_updates(sent, paths, [(0.25, 2.0), (0.6, 2.0), (1.0, 2.0)], truth,
                             static)
    assert [u.true_phase for u in updates] == [0.25, pytest.approx(0.525)]
    first, second = updates
    assert first.rest == pytest.approx(0.0, abs=1e-9) and first.end == pytest.approx(0.0, abs=1e-9)
    assert first.rest_static == pytest.approx(0.01) and first.end_static == pytest.approx(0.01)
    assert first.phase_error == 0.0 and second.phase_error == pytest.approx(0.075)
    # read at the phases it stands for (0.6 .. 1, clamped at 1 past its end), 2 cm off; against
    # the truth from 0.525 on: 0.02 + 0.075 at 0.525, falling to 0.02 at 0.6 and after
    z = np.linspace(0.525, 1.0, 50)
    expected = np.abs(np.maximum(z, 0.6) + 0.02 - z).mean()
    assert second.rest == pytest.approx(expected) and second.end == pytest.approx(0.02)


def test_a_path_from_before_the_first_sample_names_the_clocks():
    sent, truth = recording()
    static = truth[::2]
    with pytest.raises(ValueError, match='before the first gripper pose was sent.*not one clock'):
        scored_updates(sent, [path_from(0.1, 2.0, round(9.9 * S))], [(0.1, 2.0)], truth, static)
