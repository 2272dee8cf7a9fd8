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
Issue 4 extensions.

7-D position + quaternion states, Gaussian-mixture weights, paired-object frames.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from tp_promp_ros.core import (
    Basis,
    CovarianceError,
    Demo,
    DemoError,
    FrameError,
    ModelFileError,
    ProMP,
    RigidTransform,
    TPProMP,
    TPProMPError,
    ViaPoint,
)
from tp_promp_ros.core.demos import states_at
from tp_promp_ros.core.frame_sets import (
    frame_trajectories, FrameCache, FrameSpec, ScenePoses, select_frames)
from tp_promp_ros.core.frames import paired_frame, quat_multiply
from tp_promp_ros.core.metrics import position_distance, quaternion_distance, rotation_angle
from tp_promp_ros.core.mixture import fit_mixture, point_estimate_gmm_labels
from tp_promp_ros.core.model_file import load_model, save_model
from tp_promp_ros.datasets.synthetic import yaw_transform
from tp_promp_ros.datasets.synthetic_tasks import pouring_scene, pouring_with_truth, task_split

DATA = Path(__file__).parent / 'data'
Z = np.linspace(0, 1, 50)
BASIS = Basis(n_rbf=9, poly_order=1)


def axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([axis * np.sin(angle / 2), [np.cos(angle / 2)]])


def scene(rng, max_yaw=np.pi):
    return {
        'a': yaw_transform(
            rng.uniform(0.3, 0.8), rng.uniform(-0.4, 0.0), rng.uniform(-max_yaw, max_yaw)
        ),
        'b': yaw_transform(
            rng.uniform(0.3, 0.8), rng.uniform(0.1, 0.4), rng.uniform(-max_yaw, max_yaw)
        ),
    }


def oriented_demo(rng, frames, name, side=0.0):
    """
    Gripper from above a to above b.

    Orientation = a's yaw, tilting 60 degrees mid-way and turning to b's yaw.

    side: offset along b's y axis of the second half of the path (two modes: +-side), as a pour
    from b's
    left or right.
    """
    T = int(rng.integers(60, 90))
    t = np.linspace(0, 2.5, T)
    s = t / t[-1]
    h = s**3 * (10 - 15 * s + 6 * s * s)
    start = frames['a'].to_world([0.05, 0.0, 0.1])
    end = frames['b'].to_world([0.0, 0.05, 0.1] + rng.normal(0, 0.005, 3))
    bump = (4 * s * (1 - s)) ** 2
    pos = (1 - h)[:, None] * start + h[:, None] * end
    pos[:, 2] += rng.uniform(0.12, 0.18) * bump
    pos += np.outer(h, frames['b'].A @ [0.0, side, 0.0])
    qa, qb = frames['a'].quaternion, frames['b'].quaternion
    if qa @ qb < 0:
        qb = -qb
    quat = []
    for hi, bi in zip(h, bump):
        q = (1 - hi) * qa + hi * qb
        quat.append(quat_multiply(q / np.linalg.norm(q), axis_angle([1, 0, 0], np.pi / 3 * bi)))
    states = np.c_[pos + rng.normal(0, 5e-4, pos.shape), np.array(quat)]
    return Demo(t, states, frames, name)


@pytest.fixture(scope='module')
def oriented_demos():
    rng = np.random.default_rng(0)
    return [oriented_demo(rng, scene(rng), f'd{i}') for i in range(8)]


# -- 7-D ------------------------------------------------------------------------------


def test_flipped_quaternion_signs_give_the_same_model(oriented_demos):
    flipped = []
    for i, d in enumerate(oriented_demos):
        q = d.states[:, 3:].copy()
        if i == 0:
            q *= -1.0  # the reference demo entirely
        elif i % 2:
            q[::2] *= -1.0  # every other sample: breaks sign continuity
        flipped.append(Demo(d.times, np.c_[d.states[:, :3], q], d.frames, d.name))
    a, b = TPProMP.fit(oriented_demos, basis=BASIS), TPProMP.fit(flipped, basis=BASIS)
    np.testing.assert_allclose(b.promp.mean, a.promp.mean, atol=1e-12)
    np.testing.assert_allclose(b.promp.cov, a.promp.cov, atol=1e-12)


def test_seven_d_prediction_has_unit_quaternions_and_tracks_the_truth(oriented_demos):
    model = TPProMP.fit(oriented_demos, basis=BASIS)
    rng = np.random.default_rng(42)
    frames = scene(rng)
    truth = oriented_demo(rng, frames, 'truth')
    mean, cov = model.predict(frames, Z)
    assert mean.shape == (50, 7) and cov.shape == (50, 7, 7)
    np.testing.assert_allclose(np.linalg.norm(mean[:, 3:], axis=1), 1.0, atol=1e-12)
    q_true = np.stack([np.interp(Z, truth.phase, truth.states[:, k]) for k in range(3, 7)], 1)
    q_true /= np.linalg.norm(q_true, axis=1, keepdims=True)
    assert quaternion_distance(mean[:, 3:], q_true).mean() < 0.1
    assert np.degrees(rotation_angle(mean[:, 3:], q_true)).max() < 15
    assert np.all(
        np.einsum('ti,ti->t', mean[1:, 3:], mean[:-1, 3:]) > 0
    )  # sign-continuous in phase


def test_seven_d_prediction_is_continuous_as_an_objects_quaternion_changes_sign(oriented_demos):
    # a yaw of 180 deg: RigidTransform's quaternion (w >= 0) changes sign across it, so the
    # frames' world quaternions do; fused with the quaternion's sign alone flipped, not its
    # position - quaternion covariance, the mean jumped (on pouring 7 mm)
    from tp_promp_ros.core.fusion import fuse_frames

    model = TPProMP.fit(oriented_demos, basis=BASIS, frames='all')
    frames = scene(np.random.default_rng(3))
    b = frames['b']
    sides = [model.predict({**frames, 'b': yaw_transform(*b.b[:2], np.radians(yaw), b.b[2])}, Z)
             for yaw in (179.999, 180.001)]
    (m0, c0), (m1, c1) = sides
    assert np.abs(m0[:, :3] - m1[:, :3]).max() < 1e-4 and np.abs(c0 - c1)[:, :3, :3].max() < 1e-6
    # fuse_frames: a frame written as (p, -q) with its covariance alike is the same Gaussian
    means, covs = model.predict_frames(frames, Z)
    sign = np.r_[np.ones(3), -np.ones(4)]
    flipped_means, flipped_covs = means.copy(), covs.copy()
    flipped_means[:, 1] *= sign
    flipped_covs[:, 1] *= np.outer(sign, sign)
    given = means.copy(), covs.copy()
    for by_gain in (False, True):
        mean, cov = fuse_frames(means, covs, 7, by_gain)  # nothing flipped: no sign products
        again, cov_again = fuse_frames(flipped_means, flipped_covs, 7, by_gain)
        np.testing.assert_allclose(again, mean, rtol=0, atol=1e-12)
        np.testing.assert_allclose(cov_again, cov, rtol=0, atol=1e-12)
        # the frames' own arrays, unflipped, are read, never written
        assert np.array_equal(means, given[0]) and np.array_equal(covs, given[1])


def test_orientation_via_point_is_reached_and_position_only_leaves_orientation_free(
    oriented_demos,
):
    model = TPProMP.fit(oriented_demos, basis=BASIS)
    frames = scene(np.random.default_rng(7))
    mean, _ = model.predict(frames, Z)
    target_q = quat_multiply(mean[25, 3:], axis_angle([0, 0, 1], np.radians(20)))
    vp = ViaPoint(
        Z[25], mean[25, :3], std=0.002, orientation=-target_q, orientation_std=0.01
    )  # either sign
    c_mean, _ = model.condition(frames, [vp]).predict(frames, Z)
    assert np.degrees(rotation_angle(c_mean[25, 3:], target_q)) < 3
    # a position-only via-point, two prior std off along the loosest position axis
    _, cov = model.predict(frames, Z)
    var, vec = np.linalg.eigh(cov[25, :3, :3])
    target = mean[25, :3] + 2 * np.sqrt(var[-1]) * vec[:, -1]
    p_mean, p_cov = model.condition(frames, [ViaPoint(Z[25], target, std=0.002)]).predict(
        frames, Z
    )
    assert position_distance(p_mean[25, :3], target) < 3 * 0.002
    assert np.degrees(rotation_angle(p_mean[25, 3:], mean[25, 3:])) < 5
    assert np.trace(p_cov[25, 3:, 3:]) > 0.5 * np.trace(cov[25, 3:, 3:])  # orientation still free


def test_demo_with_a_quaternion_far_from_unit_norm_is_rejected(oriented_demos):
    d = oriented_demos[0]
    q = d.states[:, 3:].copy()
    q[10] *= 1.5
    with pytest.raises(
        DemoError, match=r"demo 'd0', field 'states': quaternion at sample 10 has norm 1.5"
    ):
        Demo(d.times, np.c_[d.states[:, :3], q], d.frames, d.name)


def test_metrics():
    q = axis_angle([0, 1, 0], 0.4)
    p = quat_multiply(q, axis_angle([1, 0, 0], 0.3))
    assert quaternion_distance(q, -q) == 0.0
    assert quaternion_distance(q, p) == pytest.approx(np.linalg.norm(q - p))
    assert rotation_angle(q, -p) == pytest.approx(0.3)
    assert position_distance([0, 0, 0], [3, 4, 0]) == 5.0


# -- mixture --------------------------------------------------------------------------


@pytest.fixture(scope='module')
def bimodal():
    """
    Demos ending left (+y in b's frame) or right of b, 6 of each; object yaws within +-30 degrees.

    (With yaws over the full circle the other object's position in a frame spreads on a ring, and a
    mixture then spends its components on that non-Gaussian scene geometry rather than on the
    modes.)
    """
    rng = np.random.default_rng(3)
    demos, labels = [], []
    for i in range(12):
        side = i % 2
        demos.append(
            oriented_demo(rng, scene(rng, max_yaw=0.5), f'd{i}', side=0.15 if side else -0.15)
        )
        labels.append(side)
    pos = [Demo(d.times, d.states[:, :3], d.frames, d.name) for d in demos]
    return pos, np.array(labels)


def same_partition(a, b):
    return np.array_equal(a, b) or np.array_equal(a, 1 - b)


@pytest.fixture(scope='module')
def pouring():
    """Two pouring splits (16 demos, pour from the cup's left or right), with their models."""
    splits = [task_split('pouring', seed, 16) for seed in (0, 1)]
    return [(sp, TPProMP.fit(sp.train, n_components=2)) for sp in splits]


def test_mixture_clusters_pouring_demos_into_their_modes(pouring):
    for sp, model in pouring:
        assert model.n_components == 2 and model.dim == 7
        assert same_partition(model.train_labels, np.asarray(sp.train_modes))
        np.testing.assert_allclose(model.mixture_weights, [0.5, 0.5], atol=1e-6)


def test_the_order_of_the_demos_changes_neither_the_modes_nor_their_order():
    # 4 vs 4 demos: equal weights, so "most probable first" falls back on the components'
    # numbering, which must come from the demos' content, not their order
    demos = [d.demo for d in pouring_with_truth(8, seed=0)]
    scene = pouring_scene(np.random.default_rng(99))
    z = np.linspace(0.0, 1.0, 20)
    expected = TPProMP.fit(demos, n_components=2).predict_modes(scene, z)
    for order in (demos[::-1], demos[3:] + demos[:3]):
        got = TPProMP.fit(order, n_components=2).predict_modes(scene, z)
        for a, b in zip(got, expected):
            assert a.weight == pytest.approx(b.weight, abs=1e-9)
            np.testing.assert_allclose(a.mean, b.mean, atol=1e-8)


def test_point_estimate_baseline_gives_a_labeling(bimodal):
    demos, labels = bimodal
    trajs = frame_trajectories(demos, ['a', 'b'])
    baseline = point_estimate_gmm_labels(trajs, BASIS, 2)
    assert baseline.shape == (12,) and set(baseline) == {0, 1}


def test_via_point_selects_the_mode_that_explains_it(pouring):
    for sp, model in pouring:
        scene = sp.truth.frames
        z = 0.5  # pouring
        modes = model.predict_modes(scene, [z])
        assert len(modes) == 2 and modes[0].weight >= modes[1].weight
        target = np.array([np.interp(z, sp.truth.phase, sp.truth.states[:, k]) for k in range(3)])
        top = model.condition(scene, [ViaPoint(z, target, std=0.015)]).predict_modes(scene, [z])[0]
        assert top.weight > 0.99
        assert position_distance(top.mean[0, :3], target) < 0.03
        assert (
            max(position_distance(m.mean[0, :3], target) for m in modes) > 0.1
        )  # the other mode is far


def bump_trajectories(rng, n, modes):
    """
    1-D paths z -> +-0.1 sin(pi z) (one sign per mode) plus a time-like channel.

    With jitter and noise.
    """
    trajs = []
    for i in range(n):
        z = np.linspace(0, 1, int(rng.integers(40, 70)))
        sign = modes[i % len(modes)]
        y = np.c_[
            z + 0.01 * rng.standard_normal(),
            sign * 0.1 * np.sin(np.pi * z) * (1 + 0.1 * rng.standard_normal()),
        ]
        trajs.append((z, y + 0.002 * rng.standard_normal(y.shape)))
    return trajs


def test_automatic_component_count_keeps_unimodal_demos_in_one_component():
    rng = np.random.default_rng(1)
    one = fit_mixture(bump_trajectories(rng, 12, [1]), BASIS, None, (1, 4))
    assert len(one.components) == 1 and one.weights.tolist() == [1.0]
    assert sorted(one.heldout_loglik) == [1, 2, 3, 4]
    assert max(one.heldout_loglik, key=one.heldout_loglik.get) == 1


def test_a_mixture_of_demos_that_follow_one_trajectory_says_so_without_warnings():
    import warnings
    trajs = bump_trajectories(np.random.default_rng(3), 1, [1]) * 6
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        with pytest.raises(TPProMPError, match=r'^mixture: the 6 demos follow the same '
                                               r'trajectory: nothing to split into 2 components; '
                                               r'give n_components=1$'):
            fit_mixture(trajs, BASIS, 2)
    # were: 'could not split 6 demos into 2 non-empty components' after 110 warnings of
    # k-means (0 / 0, empty clusters)
    assert [str(w.message) for w in caught] == []


def test_no_mode_is_fit_from_one_demo_where_the_demos_allow_two_each():
    # the realistic pours, 3 of each: the most likely labeling of a diagonal GMM gave 5 + 1 in
    # 23 of 60 splits (these among them), a mode of one demo with no spread of its own; of
    # those with groups of 2 or more it split seed 1 across the pours, k-means splits by them
    from tp_promp_ros.datasets.realistic import realistic_split

    for seed in (1, 3, 4, 12):
        train = realistic_split('pouring', seed=seed, n_test=1).train
        model = TPProMP.fit([r.demo() for r in train], n_components=2)
        assert min(c.summary['n_demos'] for c in model.components) >= 2
        labels, modes = model.summary['train_labels'], [r.mode for r in train]
        assert len(set(zip(labels, modes))) == 2, (seed, labels, modes)
    # one demo far from the others: no split of 2 or more each, the groups as the features give
    rng = np.random.default_rng(2)
    trajs = bump_trajectories(rng, 5, [1])
    z, y = trajs[0]
    trajs[0] = (z, y + [0.0, 1.0])
    alone = fit_mixture(trajs, BASIS, 2)
    assert sorted(np.bincount(alone.labels, minlength=2)) == [1, 4]


def test_a_fit_failing_on_demos_shorter_than_the_basis_says_so():
    # every 3rd sample of realistic pours: 7 - 11 samples against 25 basis functions; the
    # error said only 'weight covariance: not positive definite'
    from tp_promp_ros.datasets.realistic import realistic_split

    short = [Demo(d.times[::3], d.states[::3], d.frames, d.name)
             for d in (r.demo() for r in realistic_split('pouring', seed=0, n_test=1).train)]
    with pytest.raises(CovarianceError, match=r'^weight covariance: not positive definite: the '
                                              r'shortest demo has 7 samples, fewer than the '
                                              r'basis has functions \(25\); fit with fewer '
                                              r'RBFs \(n_rbf\) or longer demos$'):
        TPProMP.fit(short)


def test_given_component_count_separates_bump_modes():
    rng = np.random.default_rng(1)
    two = fit_mixture(bump_trajectories(rng, 12, [-1, 1]), BASIS, 2)
    assert (
        np.array_equal(two.labels[::2], np.full(6, two.labels[0]))
        and two.labels[0] != two.labels[1]
    )
    peaks = sorted(c.marginal([0.5])[0][0, 1] for c in two.components)
    np.testing.assert_allclose(peaks, [-0.1, 0.1], atol=0.01)


def test_mixture_with_one_component_equals_the_single_gaussian_model(bimodal):
    demos, _ = bimodal
    trajs = frame_trajectories(demos, ['a', 'b'])
    single = ProMP.fit(trajs, BASIS)
    mix = fit_mixture(trajs, BASIS, n_components=1)
    assert mix.weights.tolist() == [1.0] and set(mix.labels) == {0}
    a_mean, a_cov = single.marginal(Z)
    b_mean, b_cov = mix.components[0].marginal(Z)
    np.testing.assert_allclose(b_mean, a_mean, atol=1e-3)  # same fixed point, 1 mm
    np.testing.assert_allclose(
        np.sqrt(np.einsum('tii->ti', b_cov)), np.sqrt(np.einsum('tii->ti', a_cov)), rtol=0.02
    )


def test_block_diagonal_posterior_equals_the_full_one():
    from tp_promp_ros.core.promp import posterior, Statistics

    rng = np.random.default_rng(4)
    M, K = 3, BASIS.n_features
    trajs = [(np.linspace(0, 1, n), rng.standard_normal((n, M))) for n in (20, 31)]
    stats = Statistics(BASIS, trajs)
    blocks = np.stack(
        [np.cov(rng.standard_normal((K, 3 * K))) + 0.1 * np.eye(K) for _ in range(M)]
    )
    full = np.zeros((M * K, M * K))
    for m in range(M):
        full[m * K:(m + 1) * K, m * K:(m + 1) * K] = blocks[m]
    mean, noise = rng.standard_normal(M * K), np.array([0.1, 0.2, 0.3])
    b, f = posterior(stats, mean, blocks, noise), posterior(stats, mean, full, noise)
    np.testing.assert_allclose(b.m, f.m, atol=1e-10)
    np.testing.assert_allclose(b.loglik, f.loglik, rtol=1e-12)
    np.testing.assert_allclose(
        b.S[b.group[1], 2], f.S[f.group[1], 2 * K:3 * K, 2 * K:3 * K], atol=1e-12
    )


def test_mixture_rejects_too_few_demos(bimodal):
    demos, _ = bimodal
    with pytest.raises(Exception, match='need at least 8 demos'):
        TPProMP.fit(demos[:6], basis=BASIS, n_components=4)


# -- paired frames ----------------------------------------------------------------------


def test_paired_frame_axes():
    o = RigidTransform(b=[1.0, 1.0, 0.0])
    t = RigidTransform(b=[1.0, 3.0, 0.5])
    F = paired_frame(o, t)
    np.testing.assert_allclose(F.to_local(t.b), [np.hypot(2, 0.5), 0, 0], atol=1e-12)
    assert F.A[:, 1] @ [0, 0, 1] > 0.9 and abs(F.A[:, 1] @ F.A[:, 0]) < 1e-12  # y leans to up
    np.testing.assert_allclose(np.cross(F.A[:, 0], F.A[:, 1]), F.A[:, 2], atol=1e-12)


@pytest.mark.parametrize(
    'target, match', [([1.0, 1.0, 0.0], 'coincide'), ([1.0, 1.0, 2.0], 'parallel to the up')]
)
def test_degenerate_pairs_raise(target, match):
    with pytest.raises(FrameError, match=match):
        paired_frame(RigidTransform(b=[1.0, 1.0, 0.0]), RigidTransform(b=target))


def aiming_demo(rng, frames, name):
    """
    Return a stroke through the puck along the puck->net line.

    Fixed in the paired frame, not in either object's.
    """
    F = paired_frame(frames['puck'], frames['net'])
    T = int(rng.integers(50, 80))
    t = np.linspace(0, 1.5, T)
    s = t / t[-1]
    local = np.c_[-0.3 + 0.5 * s, np.zeros(T), 0.02 + 0.05 * (1 - s)]
    return Demo(t, F.to_world(local) + rng.normal(0, 5e-4, (T, 3)), frames, name)


def aiming_scene(rng):
    return {
        'puck': yaw_transform(
            rng.uniform(0.3, 0.8), rng.uniform(-0.4, 0.4), rng.uniform(-np.pi, np.pi)
        ),
        'net': yaw_transform(1.5, rng.uniform(-0.1, 0.1), 0.0),
    }


def test_frame_selection_picks_the_frame_that_holds_the_constraint():
    rng = np.random.default_rng(5)
    demos = [aiming_demo(rng, aiming_scene(rng), f'd{i}') for i in range(8)]
    paired = TPProMP.fit(demos, basis=BASIS, paired_frames=True)
    plain = TPProMP.fit(demos, basis=BASIS)
    assert paired.frame_names[0] == 'puck->net' and len(paired.frame_names) == 2
    assert paired.object_names == ('puck', 'net')
    scores = paired.summary['frame_scores_m2']
    assert scores['puck->net'] < 1e-5 < scores['puck']
    frames = aiming_scene(rng)
    truth = aiming_demo(np.random.default_rng(0), frames, 'truth')
    truth_z = np.stack([np.interp(Z, truth.phase, truth.states[:, k]) for k in range(3)], 1)
    err_paired = position_distance(paired.predict(frames, Z)[0], truth_z).mean()
    err_plain = position_distance(plain.predict(frames, Z)[0], truth_z).mean()
    assert err_paired < 0.005 and err_paired < 0.5 * err_plain


def test_frame_sets_objects_selected_and_all():
    rng = np.random.default_rng(5)
    demos = [aiming_demo(rng, aiming_scene(rng), f'd{i}') for i in range(8)]
    models = {
        fs: TPProMP.fit(demos, basis=BASIS, frames=fs) for fs in ('objects', 'selected', 'all')
    }
    assert models['objects'].frame_names == ('puck', 'net')
    assert (
        models['selected'].frame_names[0] == 'puck->net'
        and len(models['selected'].frame_names) == 2
    )
    assert models['all'].frame_names == ('puck', 'net', 'puck->net', 'net->puck')
    assert set(models['selected'].frame_names) < set(models['all'].frame_names)
    assert {fs: m.frame_set for fs, m in models.items()} == {fs: fs for fs in models}
    alias = TPProMP.fit(demos, basis=BASIS, paired_frames=True)  # the older name of 'selected'
    assert alias.frame_set == 'selected' and alias.frame_names == models['selected'].frame_names
    frames = aiming_scene(rng)
    np.testing.assert_array_equal(
        alias.predict(frames, Z)[0], models['selected'].predict(frames, Z)[0]
    )
    truth = states_at(aiming_demo(np.random.default_rng(0), frames, 'truth'), Z)
    err = {
        fs: position_distance(m.predict(frames, Z)[0], truth).mean() for fs, m in models.items()
    }
    # the stroke is fixed in the pair frame: every set holding it beats own frames alone
    assert err['all'] < 0.005 and err['selected'] < 0.005 and err['all'] < 0.5 * err['objects']


def test_frame_set_all_has_every_ordered_pair_and_bad_requests_say_why():
    rng = np.random.default_rng(2)
    demos = []
    for i in range(4):
        frames = {
            **scene(rng),
            'c': yaw_transform(rng.uniform(0.9, 1.0), rng.uniform(-0.4, 0.4), 0.0),
        }
        demos.append(
            Demo(
                np.linspace(0, 1, 20),
                np.linspace(frames['a'].b, frames['c'].b, 20) + rng.normal(0, 1e-3, (20, 3)),
                frames,
                f'd{i}',
            )
        )
    model = TPProMP.fit(demos, basis=BASIS, frames='all')
    assert model.frame_names == ('a', 'b', 'c', 'a->b', 'a->c', 'b->a', 'b->c', 'c->a', 'c->b')
    with pytest.raises(
        TPProMPError, match=r"frames must be one of \['objects', 'selected', 'all'\], got 'pairs'"
    ):
        TPProMP.fit(demos, basis=BASIS, frames='pairs')
    with pytest.raises(
        TPProMPError, match="paired_frames=True is frames='selected', but frames='all'"
    ):
        TPProMP.fit(demos, basis=BASIS, frames='all', paired_frames=True)
    same = {**demos[2].frames, 'b': demos[2].frames['a']}  # b on top of a: no pair direction
    demos[2] = Demo(demos[2].times, demos[2].states, same, 'd2')
    with pytest.raises(FrameError, match=r"demo 'd2': frame 'a->b': the two objects coincide"):
        TPProMP.fit(demos, basis=BASIS, frames='all')


def test_fits_sharing_a_frame_cache_equal_fits_on_their_own():
    """A validation's shared FrameCache changes nothing: the same fits, the same errors."""
    rng = np.random.default_rng(5)
    demos = [aiming_demo(rng, aiming_scene(rng), f'd{i}') for i in range(8)]
    cache = FrameCache()
    for train in (demos[1:], demos[:-1], demos):  # folds, then all: the same demo objects
        for fs in ('objects', 'selected', 'all'):
            shared = TPProMP.fit(train, basis=BASIS, frames=fs, frame_cache=cache)
            alone = TPProMP.fit(train, basis=BASIS, frames=fs)
            assert shared.frame_names == alone.frame_names
            np.testing.assert_array_equal(shared.promp.mean, alone.promp.mean)
            np.testing.assert_array_equal(shared.promp.cov, alone.promp.cov)
            assert shared.summary.get('frame_scores_m2') == alone.summary.get('frame_scores_m2')
    np.testing.assert_array_equal(
        frame_trajectories(demos, ('puck', 'net'), cache=cache)[3][1],
        frame_trajectories(demos, ('puck', 'net'))[3][1],
    )
    same = {**demos[2].frames, 'net': demos[2].frames['puck']}  # no pair direction
    bad = demos[:2] + [Demo(demos[2].times, demos[2].states, same, 'd2')]
    for _ in range(2):  # raised again from the cache, with its demo
        with pytest.raises(FrameError, match=r"demo 'd2': frame 'puck->net': the two objects"):
            TPProMP.fit(bad, basis=BASIS, frames='all', frame_cache=cache)


def test_a_frame_cache_selects_a_training_sets_frames_once(monkeypatch):
    """The fits of one training set (basis sizes) share its selection; each has its scores."""
    rng = np.random.default_rng(5)
    demos = [aiming_demo(rng, aiming_scene(rng), f'd{i}') for i in range(6)]
    calls = []
    monkeypatch.setattr('tp_promp_ros.core.frame_sets.select_frames',
                        lambda *args: calls.append(len(args[0])) or select_frames(*args))
    cache = FrameCache()
    fits = [TPProMP.fit(demos[1:], basis=Basis(n_rbf=n, poly_order=1), frames='selected',
                        frame_cache=cache) for n in (5, 9)]
    assert calls == [5]
    frames, scores = select_frames(demos[1:], ('puck', 'net'), (0.0, 0.0, 1.0))
    assert fits[0].frames == fits[1].frames == frames
    fits[0].summary['frame_scores_m2'].clear()  # one fit's summary is not the other's
    assert fits[1].summary['frame_scores_m2'] == scores and len(scores) == 4
    TPProMP.fit(demos[:-1], basis=BASIS, frames='selected', frame_cache=cache)
    assert calls == [5, 5]  # another training set: selected anew


def test_a_scene_keeps_its_paired_frames_as_a_dict_would_make_them():
    """A ScenePoses makes each paired frame once, the plain dict's to the bit; errors again."""
    rng = np.random.default_rng(5)
    demo = aiming_demo(rng, aiming_scene(rng), 'd0')
    scene = ScenePoses(demo.frames)
    pair, up = FrameSpec('puck', 'net'), (0.0, 0.0, 1.0)
    first = pair.pose(scene, up)
    assert pair.pose(scene, np.array(up)) is first and len(scene.paired) == 1
    plain = pair.pose(demo.frames, up)
    np.testing.assert_array_equal(first.A, plain.A)
    np.testing.assert_array_equal(first.b, plain.b)
    assert FrameSpec('puck').pose(scene, up) is demo.frames['puck'] and len(scene.paired) == 1
    model = TPProMP.fit([aiming_demo(rng, aiming_scene(rng), f'd{i}') for i in range(4)],
                        basis=BASIS, frames='all')
    np.testing.assert_array_equal(model.predict(scene, Z)[0], model.predict(demo.frames, Z)[0])
    on_top = ScenePoses({**demo.frames, 'net': demo.frames['puck']})
    for _ in range(2):
        with pytest.raises(FrameError, match="frame 'puck->net': the two objects coincide"):
            pair.pose(on_top, up)


# -- model files ----------------------------------------------------------------------


def test_model_file_carries_mixture_paired_frames_and_orientation(
    tmp_path, bimodal, oriented_demos
):
    demos, _ = bimodal
    rng = np.random.default_rng(9)
    frames = scene(rng, max_yaw=0.5)
    for model in (
        TPProMP.fit(demos, basis=BASIS, n_components=2, paired_frames=True),
        TPProMP.fit(oriented_demos, basis=BASIS),
    ):
        loaded = load_model(save_model(model, tmp_path / 'm.npz'), TPProMP)
        assert (
            loaded.frame_names == model.frame_names and loaded.n_components == model.n_components
        )
        assert (
            loaded.dim == model.dim and loaded.train_labels.tolist() == model.train_labels.tolist()
        )
        for a, b in zip(model.predict_modes(frames, Z), loaded.predict_modes(frames, Z)):
            assert a.weight == b.weight
            np.testing.assert_allclose(b.mean, a.mean, atol=1e-12, rtol=0)
            np.testing.assert_allclose(b.cov, a.cov, atol=1e-12, rtol=0)


@pytest.mark.parametrize('frames', ['objects', 'selected', 'all'])
def test_model_file_carries_the_frame_set(tmp_path, frames):
    rng = np.random.default_rng(5)
    demos = [aiming_demo(rng, aiming_scene(rng), f'd{i}') for i in range(6)]
    model = TPProMP.fit(demos, basis=BASIS, frames=frames)
    path = save_model(model, tmp_path / 'm.npz')
    with np.load(path) as z:
        meta = json.loads(str(z['meta']))
    assert meta['version'] == 3 and meta['frame_set'] == frames
    loaded = load_model(path, TPProMP)
    assert loaded.frame_set == frames and loaded.frame_names == model.frame_names
    scene_ = aiming_scene(rng)
    np.testing.assert_allclose(
        loaded.predict(scene_, Z)[0], model.predict(scene_, Z)[0], atol=1e-12, rtol=0
    )


def test_a_frame_set_that_does_not_match_the_frames_is_a_model_file_error(tmp_path):
    rng = np.random.default_rng(5)
    path = save_model(TPProMP.fit(
        [aiming_demo(rng, aiming_scene(rng), f'd{i}') for i in range(4)], basis=BASIS
    ), tmp_path / 'm.npz')
    with np.load(path) as z:
        parts = {k: z[k] for k in z.files}
    meta = json.loads(str(parts['meta']))
    for frame_set, message in (
        ('all', "inconsistent model contents .*are not frame set 'all'"),
        (None, 'meta.frame_set: expected a frame set name, got None'),
    ):
        np.savez(
            tmp_path / 'bad.npz',
            **{**parts, 'meta': np.array(json.dumps({**meta, 'frame_set': frame_set}))},
        )
        with pytest.raises(ModelFileError, match='bad.npz: ' + message):
            load_model(tmp_path / 'bad.npz', TPProMP)


def test_format_version_2_files_still_load():
    """
    A version-2 file (written before frame sets) with a selected pair frame.

    Its frame set is read off.
    """
    model = load_model(DATA / 'model_v2_shooting_paired.npz', TPProMP)
    want = np.load(DATA / 'model_v2_expected.npz')
    frames = {
        'puck': RigidTransform(want['puck_A'], want['puck_b']),
        'net': RigidTransform(want['net_A'], want['net_b']),
    }
    mean, cov = model.predict(frames, want['phases'])
    np.testing.assert_allclose(mean, want['mean'], atol=1e-12)
    np.testing.assert_allclose(cov, want['cov'], atol=1e-15)
    assert model.frame_names == ('puck->net', 'net') and model.frame_set == 'selected'


def test_format_version_1_files_still_load():
    model = load_model(DATA / 'model_v1_pick_place.npz', TPProMP)
    want = np.load(DATA / 'model_v1_expected.npz')
    frames = {
        'object_a': RigidTransform(want['a_A'], want['a_b']),
        'object_b': RigidTransform(want['b_A'], want['b_b']),
    }
    mean, cov = model.predict(frames, want['phases'])
    np.testing.assert_allclose(mean, want['mean'], atol=1e-12)
    np.testing.assert_allclose(cov, want['cov'], atol=1e-15)
    assert model.n_components == 1 and model.frame_names == ('object_a', 'object_b')
    assert model.frame_set == 'objects'
