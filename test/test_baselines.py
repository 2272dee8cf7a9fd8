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
Baselines.

TP-GMM regression and fusion, DMP dynamics, start/end placement, the conditioned global ProMP.
"""

import numpy as np
import pytest
from tp_promp_ros.core import Demo
from tp_promp_ros.core import FrameError
from tp_promp_ros.core import RigidTransform
from tp_promp_ros.core import TPProMPError
from tp_promp_ros.core.frames import quat_to_matrix
from tp_promp_ros.datasets.synthetic import extrapolation_split_with_truth
from tp_promp_ros.datasets.synthetic import pick_and_place
from tp_promp_ros.evaluation.baselines import ConditionedGlobalProMP
from tp_promp_ros.evaluation.baselines import DMP
from tp_promp_ros.evaluation.baselines import Endpoints
from tp_promp_ros.evaluation.baselines import mean_trajectory
from tp_promp_ros.evaluation.baselines import SceneDMP
from tp_promp_ros.evaluation.baselines import states_at
from tp_promp_ros.evaluation.baselines import TPGMM

Z = np.linspace(0.0, 1.0, 51)


@pytest.fixture(scope='module')
def split():
    return extrapolation_split_with_truth(seed=5, n_train=7)


def _rotation(yaw):
    return quat_to_matrix([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])


def _line_demos(frame, n=4, seed=0):
    """Demos whose positions are a + b t + noise in world, all with the same single frame."""
    rng = np.random.default_rng(seed)
    demos = []
    for i in range(n):
        t = np.sort(rng.uniform(0.0, 3.0, 40))
        t = np.concatenate([[0.0], t, [3.0]])
        states = np.array([0.4, -0.1, 0.2]) + np.outer(t / 3.0, [0.2, 0.3, -0.1]) + rng.normal(
            0, 0.01, (len(t), 3))
        demos.append(Demo(t, states, {'obj': frame}, f'line_{i}'))
    return demos


# -- TP-GMM ------------------------------------------------------------------------------------
def test_tpgmm_one_frame_one_component_is_linear_regression_on_time():
    frame = RigidTransform(_rotation(0.7), [0.3, -0.2, 0.05])
    demos = _line_demos(frame)
    model = TPGMM.fit(demos, 1, reg_covar=1e-12)
    mean, cov = model.predict({'obj': frame}, Z)
    t = np.concatenate([d.phase for d in demos])
    x = np.concatenate([d.states for d in demos])
    design = np.column_stack([np.ones_like(t), t])
    coef, *_ = np.linalg.lstsq(design, x, rcond=None)  # ordinary least squares x ~ t
    np.testing.assert_allclose(mean, np.column_stack([np.ones_like(Z), Z]) @ coef, atol=1e-9)
    residual = x - design @ coef
    want_cov = residual.T @ residual / len(t)  # ML residual covariance
    np.testing.assert_allclose(cov, np.broadcast_to(want_cov, cov.shape), atol=1e-9)
    assert model.n_components == 1 and model.frame_names == ('obj',)


def test_tpgmm_regression_matches_the_dense_mixture_conditional():
    rng = np.random.default_rng(1)
    K, R, D = 3, 2, 3
    n = 1 + R * D
    A = rng.standard_normal((K, n, n))
    covs = A @ np.swapaxes(A, 1, 2) + 0.5 * np.eye(n)
    means = rng.standard_normal((K, n))
    means[:, 0] = [0.1, 0.5, 0.9]
    priors = np.array([0.2, 0.5, 0.3])
    model = TPGMM(priors, means, covs, ('a', 'b'), D)
    mean, cov = model.regress([0.3, 0.75])
    for i, t in enumerate([0.3, 0.75]):
        w = priors * np.exp(-0.5 * (t - means[:, 0]) ** 2 / covs[:, 0, 0]) / np.sqrt(covs[:, 0, 0])
        w /= w.sum()
        for r in range(R):
            sl = slice(1 + r * D, 1 + (r + 1) * D)
            mus = [
                means[k, sl] + covs[k, sl, 0] / covs[k, 0, 0] * (t - means[k, 0]) for k in range(K)
            ]
            sig = [
                covs[k, sl, sl] - np.outer(covs[k, sl, 0], covs[k, 0, sl]) / covs[k, 0, 0]
                for k in range(K)
            ]
            m = sum(w[k] * mus[k] for k in range(K))
            S = sum(w[k] * (sig[k] + np.outer(mus[k], mus[k])) for k in range(K)) - np.outer(m, m)
            np.testing.assert_allclose(mean[i, r], m, atol=1e-12)
            np.testing.assert_allclose(cov[i, r], S, atol=1e-10)


def test_tpgmm_identical_frames_keep_the_mean_and_halve_the_covariance():
    rng = np.random.default_rng(2)
    K, D = 2, 3
    block = rng.standard_normal((K, 1 + D, 1 + D))
    block = block @ np.swapaxes(block, 1, 2) + 0.3 * np.eye(1 + D)
    one = TPGMM([0.4, 0.6], rng.standard_normal((K, 1 + D)), block, ('a',), D)
    # Two frames with the same local Gaussians and, in the scene, the same pose.
    means = np.concatenate([one.means, one.means[:, 1:]], axis=1)
    covs = np.zeros((K, 1 + 2 * D, 1 + 2 * D))
    for k in range(K):
        idx = np.r_[0, 1:1 + D]
        covs[k][np.ix_(idx, idx)] = block[k]
        idx2 = np.r_[0, 1 + D:1 + 2 * D]
        covs[k][np.ix_(idx2, idx2)] = block[k]
    two = TPGMM(one.priors, means, covs, ('a', 'b'), D)
    pose = RigidTransform(_rotation(-1.2), [0.5, 0.1, 0.0])
    m1, c1 = one.predict({'a': pose}, Z)
    m2, c2 = two.predict({'a': pose, 'b': pose}, Z)
    np.testing.assert_allclose(m2, m1, atol=1e-12)
    np.testing.assert_allclose(c2, c1 / 2, atol=1e-12)


def test_tpgmm_start_follows_object_a_and_end_object_b(split):
    train, test, truth = split
    model = TPGMM.fit(train, 4)
    mean, cov = model.predict(test.frames, [0.0, 1.0])
    true_ends = states_at(truth, [0.0, 1.0])
    assert np.linalg.norm(mean - true_ends,
                          axis=1).max() < 0.04  # ~1.7 cm offset jitter is the floor
    assert cov.shape == (2, 3, 3) and np.linalg.eigvalsh(cov).min() > 0
    # object_a's frame is the tight one at the start, object_b's at the end, and its world mean is
    # the
    # training start offset in object_a's frame carried to the test scene's object_a (to ~1 cm: the
    # regression is linear in the phase within each component)
    means, covs = model.predict_frames(test.frames, [0.0, 1.0])
    spread = np.trace(covs, axis1=2, axis2=3)
    assert spread[0, 0] < 0.2 * spread[0, 1] and spread[1, 1] < 0.2 * spread[1, 0]
    start_local = np.mean([d.frames['object_a'].to_local(d.states[0]) for d in train], axis=0)
    assert np.linalg.norm(means[0, 0] - test.frames['object_a'].to_world(start_local)) < 0.02


def test_tpgmm_selection_keeps_the_candidate_best_on_the_validation_demo(split):
    train, test, _ = split
    model = TPGMM.fit_selected(train[:6], train[6], candidates=(2, 3, 5))
    scores = model.summary['validation_error_m']
    assert sorted(scores) == [2, 3, 5]
    assert model.n_components == min(scores, key=scores.get)
    want = np.linalg.norm(
        TPGMM.fit(train[:6], model.n_components).predict(train[6].frames, np.linspace(
            0, 1, 101))[0] - states_at(train[6], np.linspace(0, 1, 101)), axis=1).mean()
    assert scores[model.n_components] == pytest.approx(want, rel=1e-12)


def test_tpgmm_selection_skips_candidates_that_cannot_be_fit(split):
    train, test, _ = split
    model = TPGMM.fit_selected(train[:2], train[6], candidates=(60, 2))
    assert model.n_components == 2 and list(model.summary['validation_error_m']) == [2]
    assert 'samples in each of 60 equal phase intervals' in model.summary['failed_candidates'][60]
    with pytest.raises(
            TPProMPError,
            match='no candidate number of components could be fit: TP-GMM: 60 components'):
        TPGMM.fit_selected(train[:2], train[6], candidates=(60,))


def test_tpgmm_bad_input(split):
    train, test, _ = split
    with pytest.raises(TPProMPError, match='at least 1 component'):
        TPGMM.fit(train, 0)
    with pytest.raises(TPProMPError, match='samples in each of 60 equal phase intervals'):
        TPGMM.fit(train[:2], 60)
    with pytest.raises(TPProMPError, match='no candidate'):
        TPGMM.fit_selected(train[:6], train[6], candidates=())
    with pytest.raises(TPProMPError, match='validation demo must be a Demo'):
        TPGMM.fit_selected(train[:6], None)
    model = TPGMM.fit(train, 2)
    with pytest.raises(FrameError, match='missing frame'):
        model.predict({'object_a': test.frames['object_a']}, Z)


# -- DMP ---------------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def mean_demo():
    demos = pick_and_place(6, seed=4)
    return demos, mean_trajectory(demos, np.linspace(0.0, 1.0, 200))


def test_dmp_reproduces_its_demonstration(mean_demo):
    _, y = mean_demo
    s = np.linspace(0.0, 1.0, 200)
    dmp = DMP.learn(s, y)
    out = dmp.rollout(s)
    assert np.linalg.norm(out - y, axis=1).max() < 0.005                    # metres
    np.testing.assert_allclose(out[0], y[0], atol=1e-12)


def test_dmp_is_translation_invariant_and_scales_with_the_goal_offset(mean_demo):
    _, y = mean_demo
    s = np.linspace(0.0, 1.0, 200)
    dmp = DMP.learn(s, y)
    base = dmp.rollout(Z)
    shift = np.array([0.1, -0.25, 0.03])
    np.testing.assert_allclose(dmp.rollout(Z, y[0] + shift, y[-1] + shift), base + shift,
                               atol=1e-12)
    # Ijspeert scaling: a goal offset k (g - y0) from any start gives k times the movement relative
    # to the start
    y0 = np.array([0.2, 0.1, 0.4])
    k = np.array([2.0, -0.5, 1.5])
    scaled = dmp.rollout(Z, y0, y0 + k * (y[-1] - y[0]))
    np.testing.assert_allclose(scaled - y0, k * (base - y[0]), atol=1e-10)


def test_scene_dmp_starts_at_the_scene_start_point(split):
    train, test, truth = split
    model = SceneDMP.fit(train)
    states, cov = model.predict(test.frames, Z)
    start, end = model.endpoints.positions(test.frames)
    assert cov is None and states.shape == (len(Z), 3)
    np.testing.assert_allclose(states[0], start, atol=1e-12)
    assert np.linalg.norm(states[-1] - end) < 0.03


def test_dmp_bad_input():
    s = np.linspace(0.0, 1.0, 10)
    with pytest.raises(TPProMPError, match='from 0 to 1'):
        DMP.learn(s[1:], np.zeros((9, 3)))
    with pytest.raises(TPProMPError, match='trajectory'):
        DMP.learn(s, np.zeros((9, 3)))
    with pytest.raises(TPProMPError, match='at least 1 basis'):
        DMP.learn(s, np.zeros((10, 3)), n_basis=0)


# -- start / end placement and the global ProMP -------------------------------------------------
def test_endpoints_default_to_the_mean_training_offsets_from_the_first_and_last_frame(split):
    train, test, _ = split
    ep = Endpoints().fitted(train)
    assert (ep.start_frame, ep.end_frame) == ('object_a', 'object_b') and ep.is_fitted
    want = np.mean([d.states[0] - d.frames['object_a'].b for d in train], axis=0)
    np.testing.assert_allclose(ep.start_offset, want, atol=1e-15)
    start, end = ep.positions(test.frames)
    np.testing.assert_allclose(start, test.frames['object_a'].b + want, atol=1e-15)
    given = Endpoints(end_frame='object_a', end_offset=(0.0, 0.0, 0.2)).fitted(train)
    np.testing.assert_allclose(
        given.positions(test.frames)[1], test.frames['object_a'].b + [0, 0, 0.2])
    np.testing.assert_allclose(given.start_offset, want, atol=1e-15)


def test_endpoints_bad_input(split):
    train, test, _ = split
    with pytest.raises(TPProMPError, match='start offset: expected 3 finite numbers'):
        Endpoints(start_offset=(0.0, np.nan, 0.0))
    with pytest.raises(FrameError, match='missing frame'):
        Endpoints(start_frame='cup').fitted(train)
    with pytest.raises(TPProMPError, match='not fitted'):
        Endpoints().positions(test.frames)


def test_conditioned_global_promp_passes_through_the_scene_start_and_end(split):
    train, test, _ = split
    model = ConditionedGlobalProMP.fit(train, via_std=0.002)
    mean, cov = model.predict(test.frames, [0.0, 0.5, 1.0])
    start, end = model.endpoints.positions(test.frames)
    assert np.linalg.norm(mean[0] - start) < 0.004 and np.linalg.norm(mean[2] - end) < 0.004
    assert np.trace(cov[0]) < 0.1 * np.trace(cov[1])  # pinned at the ends, free in between
    vps = model.via_points(test.frames)
    assert [v.phase for v in vps] == [0.0, 1.0] and vps[0].std == 0.002


# -- resampling
# ------------------------------------------------------------------------------------
def test_states_at_and_mean_trajectory():
    t = np.linspace(0.0, 2.0, 21)
    line = Demo(t, np.column_stack([t, 2 * t, np.ones_like(t)]), {}, 'line')
    np.testing.assert_allclose(states_at(line, [0.0, 0.25, 1.0]),
                               [[0, 0, 1], [0.5, 1, 1], [2, 4, 1]], atol=1e-12)
    q = np.tile([0.0, 0.0, np.sin(0.2), np.cos(0.2)], (len(t), 1))
    a = Demo(t, np.column_stack([line.states, q]), {}, 'a')
    b = Demo(t, np.column_stack([line.states + 0.1, -q]), {}, 'b')  # same rotation, other sign
    mean = mean_trajectory([a, b], [0.0, 0.5, 1.0])
    np.testing.assert_allclose(mean[:, 3:], np.tile(q[0], (3, 1)), atol=1e-12)
    np.testing.assert_allclose(mean[:, :3], states_at(line, [0.0, 0.5, 1.0]) + 0.05, atol=1e-12)
    with pytest.raises(TPProMPError, match='differ in dimension'):
        mean_trajectory([line, a], Z)
