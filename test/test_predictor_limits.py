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

"""The predictor's rate limit, work budget, trust root and input rounding, without ROS."""

import os

import numpy as np
import pytest
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.demos import MAX_COORDINATE_M, MIN_STD_M
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.synthetic import pick_and_place
from tp_promp_ros.datasets.synthetic_tasks import pouring_with_truth
from tp_promp_ros.nodes.inputs import float32_std
from tp_promp_ros.nodes.model_source import ModelSource, trust_root, TrustError
from tp_promp_ros.nodes.pacing import ClockWatch, RateLimit
from tp_promp_ros.nodes.parameters import (component_weights, MAX_POINTS, MAX_VIA_POINTS,
                                           MIN_WEIGHTS, over_budget, PLAN_BUDGET_S,
                                           plan_seconds, PREDICTION_BUDGET_S, prediction_seconds,
                                           PREDICTOR)

S = 1_000_000_000  # ns


def test_the_rate_limit_never_waits_longer_than_one_interval_whatever_the_clock_does():
    rate = RateLimit()
    assert rate.wait(1000 * S, 10.0) == 0.0  # nothing published yet
    rate.mark(1000 * S)
    assert rate.wait(1000 * S + S // 40, 10.0) == pytest.approx(0.075)
    assert rate.wait(1000 * S + S // 10, 10.0) == 0.0
    assert rate.wait(10 * S, 10.0) == 0.0  # set back 990 s: the old code waited 990.1 s
    assert rate.wait(5000 * S, 10.0) == 0.0  # forward
    assert rate.wait(1000 * S, 1e-3) == pytest.approx(1000.0)  # the slowest rate allowed


def test_a_clock_going_back_is_seen_once_per_jump():
    watch = ClockWatch()
    assert [watch.back(t * S) for t in (0, 1000, 1001, 10, 11, 11, 3)] == [
        0, 0, 0, 991 * S, 0, 0, 8 * S,
    ]


def test_the_budget_refuses_what_would_take_too_long_and_the_defaults_fit():
    defaults = {n: s.default for n, s in PREDICTOR.items()}
    # the default settings with a default learner model (n_rbf 21, 2 frames, 3-D: 150 weights)
    assert over_budget(defaults['n_points'], (150,), defaults['max_via_points']) is None
    # an n_rbf 396 model: 2400 weights (the most a model may have) x 100 points
    reason = over_budget(100, (2400,), 20)
    assert reason == ('n_points 100 x 2400 model weights with up to 22 via-points would take '
                      'about 320 ms per prediction, over the 50 ms budget')
    # the plan is budgeted on its own: 2400 weights at 9000 points is 5.2 s to build
    assert over_budget(9000, (2400,), 0).startswith(
        'n_points 9000 x 2400 model weights: building the prediction plan would take about 5')
    assert plan_seconds(9000, (2400,)) > PLAN_BUDGET_S
    # each component's W^2, not (sum W)^2: two modes of 700 build as fast as 2 x 1 mode
    assert plan_seconds(100, (700, 700)) == pytest.approx(2 * plan_seconds(100, (700,)), rel=0.1)
    assert plan_seconds(100, (700, 700)) < 0.6 * plan_seconds(100, (1400,))
    # the static caps are what the smallest model can do within the budget, and no more
    assert prediction_seconds(MAX_POINTS, (MIN_WEIGHTS,), 0) <= PREDICTION_BUDGET_S
    assert prediction_seconds(MAX_POINTS + 1, (MIN_WEIGHTS,), 0) > PREDICTION_BUDGET_S
    assert plan_seconds(MAX_POINTS, (MIN_WEIGHTS,)) <= PLAN_BUDGET_S
    assert over_budget(2, (MIN_WEIGHTS,), MAX_VIA_POINTS) is None
    assert over_budget(2, (MIN_WEIGHTS,), MAX_VIA_POINTS + 2) is not None
    assert PREDICTOR['n_points'].high == MAX_POINTS
    assert PREDICTOR['max_via_points'].high == MAX_VIA_POINTS
    assert PREDICTOR['max_via_points'].read_only and PREDICTOR['max_obstacles'].read_only


@pytest.fixture(scope='module')
def pouring_all_frames():
    """Return a 7-D model of every frame (own and pair frames), n_rbf 21: 700 weights."""
    demos = [sd.demo for sd in pouring_with_truth(8, seed=3)]
    return TPProMP.fit(demos, Basis(n_rbf=21), frames='all', learner='ridge')


def test_a_7d_all_frames_model_fits_the_default_budget(pouring_all_frames):
    model = pouring_all_frames
    defaults = {n: s.default for n, s in PREDICTOR.items()}
    assert model.dim == 7 and model.n_frames == 4 and component_weights(model) == (700,)
    # issue 19's estimate counted the cold plan on every prediction: 74 ms, refused
    assert over_budget(defaults['n_points'], component_weights(model),
                       defaults['max_via_points']) is None
    assert plan_seconds(defaults['n_points'], (700,)) == pytest.approx(0.0054)
    assert prediction_seconds(defaults['n_points'], (700,), 22) == pytest.approx(0.0483, abs=1e-4)


def test_a_model_over_the_budget_is_still_refused_with_the_reason(pouring_all_frames):
    # 2 modes of 700 weights with up to 22 via-points: 86 ms estimated per prediction
    reason = over_budget(100, (700, 700), 20)
    assert reason == ('n_points 100 x 700+700 model weights with up to 22 via-points would take '
                      'about 86 ms per prediction, over the 50 ms budget')
    assert over_budget(400, component_weights(pouring_all_frames), 20).endswith(
        'per prediction, over the 50 ms budget')


def test_the_declared_ranges_are_the_cores_and_a_timer_rclpy_can_make():
    assert (PREDICTOR['via_point_std'].low, PREDICTOR['via_point_std'].high) == (
        MIN_STD_M, MAX_COORDINATE_M,
    )
    assert PREDICTOR['via_point_std'].reason('via_point_std', 1e-12)
    assert PREDICTOR['obstacle_margin'].reason('obstacle_margin', 1e300)
    assert PREDICTOR['max_rate'].reason('max_rate', 1e-12)
    # the longest wait of the rate limit, in int64 nanoseconds
    assert 1e9 / PREDICTOR['max_rate'].low < 2 ** 63


def test_a_float32_tolerance_at_a_bound_is_the_bound():
    assert float(np.float32(1e-9)) < MIN_STD_M
    assert float32_std(float(np.float32(1e-9))) == MIN_STD_M
    assert float32_std(float(np.float32(1e6))) == MAX_COORDINATE_M
    assert float32_std(0.005) == 0.005 and float32_std(0.0) == 0.0
    assert float32_std(1e-10) == 1e-10  # really outside: left to the core's refusal


@pytest.fixture
def cwd(tmp_path):
    old = os.getcwd()
    os.chdir(tmp_path)
    try:
        yield tmp_path
    finally:
        os.chdir(old)


def test_the_trust_root_is_never_a_directory_every_user_may_write_to(tmp_path):
    shared = tmp_path / 'shared'
    shared.mkdir()
    shared.chmod(0o1777)
    with pytest.raises(TrustError, match=r'writable by every user .*set model_dir'):
        trust_root('', str(shared / 'model.npz'))
    shared.chmod(0o777)  # world-writable without the sticky bit
    with pytest.raises(TrustError):
        trust_root('', str(shared / 'model.npz'))
    shared.chmod(0o1755)  # sticky only
    with pytest.raises(TrustError):
        trust_root('', str(shared / 'model.npz'))
    shared.chmod(0o755)
    assert trust_root('', str(shared / 'model.npz')) == (str(shared), str(shared / 'model.npz'))
    # an explicit model_dir is the operator's choice
    assert trust_root(str(tmp_path), 'shared/model.npz') == (str(tmp_path), 'shared/model.npz')
    assert trust_root('', '') == ('', '')


def test_a_relative_path_is_the_current_model_as_it_resolves_in_the_trust_root(cwd):
    """
    Before, it was looked up in the working directory: never current, so re-announcing it reloaded.

    Reloading it stopped a followed motion.
    """
    root = cwd / 'models'
    root.mkdir()
    model = TPProMP.fit(pick_and_place(4, seed=5), basis=Basis(n_rbf=4), learner='ridge')
    save_model(model, root / 'm.npz')
    source = ModelSource(str(root))
    assert not source.is_current('m.npz')  # no model loaded yet
    source.load('m.npz', np.linspace(0, 1, 10), 20, lambda plan: None)
    assert source.is_current('m.npz') and source.is_current(str(root / 'm.npz'))
    assert source.is_current('../models/m.npz')  # the same file, as a load finds it
    assert not source.is_current('a\x00b.npz')  # no load would take it (was ValueError)
    save_model(model.replaced(duration=model.duration + 1.0), root / 'm.npz')
    assert not source.is_current('m.npz')  # rewritten


def test_a_relative_model_path_is_joined_once(cwd):
    (cwd / 'trusted').mkdir()
    root, path = trust_root('', 'trusted/model.npz')
    assert root == os.path.realpath(cwd / 'trusted')
    assert path == str(cwd / 'trusted' / 'model.npz')  # absolute: not joined to root again
