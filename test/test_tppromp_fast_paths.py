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
TPProMP's fast paths against dense formulas.

Prediction keeps per-phase information per model and component, looks phases up by their bytes,
checks valid scenes in one vectorised test, and conditioning keeps H cov per via-point phases and
builds the conditioned model without checking it again.  Every such shortcut must give what the
dense textbook formulas give, and reject what the full checks reject.
"""

import numpy as np
import pytest

from tp_promp_ros.core import (
    CovarianceError,
    FrameError,
    PhaseError,
    ProMP,
    RigidTransform,
    TPProMP,
    TPProMPError,
    ViaPoint,
)
from tp_promp_ros.core import tppromp as tppromp_module
from tp_promp_ros.core.basis import CACHE_SIZE
from tp_promp_ros.core.demos import check_frame_poses
from tp_promp_ros.core.errors import RangeError
from tp_promp_ros.datasets.synthetic import extrapolation_split_with_truth, pick_and_place


@pytest.fixture(scope='module')
def model():
    return TPProMP.fit(pick_and_place(8, seed=11))


@pytest.fixture(scope='module')
def scene():
    _, test, _ = extrapolation_split_with_truth(seed=3)
    return test.frames


def other_scene(scene, seed):
    rng = np.random.default_rng(seed)
    yaw = rng.uniform(-1, 1)
    return {
        n: RigidTransform.from_pose(
            p.b + rng.normal(0, 0.1, 3), [0, 0, np.sin(yaw / 2), np.cos(yaw / 2)]
        )
        for n, p in scene.items()
    }


def dense_prediction(promp, poses, z):
    """World mean and cov from Phi cov Phi^T + noise per frame and inverses of the frames' covs."""
    M = promp.n_dims
    psi = promp.basis._evaluate(np.asarray(z, dtype=float))
    means, covs = [], []
    for t in range(len(psi)):
        Phi = np.kron(np.eye(M), psi[t])
        mean = Phi @ promp.mean
        cov = Phi @ promp.cov @ Phi.T + np.diag(promp.noise_var)
        precision, info = np.zeros((3, 3)), np.zeros(3)
        for r, pose in enumerate(poses):
            s = slice(3 * r, 3 * r + 3)
            P = np.linalg.inv(pose.A @ cov[s, s] @ pose.A.T)
            precision += P
            info += P @ (pose.A @ mean[s] + pose.b)
        covs.append(np.linalg.inv(precision))
        means.append(covs[-1] @ info)
    return np.array(means), np.array(covs)


def dense_condition(promp, poses, vias):
    """Return the dense Kalman update of the stacked weights on world via-points in each frame."""
    H, y, blocks = [], [], []
    for vp in vias:
        H.append(np.kron(np.eye(promp.n_dims), promp.basis._evaluate(np.array([vp.phase]))))
        cov = vp.std ** 2 * np.eye(3) if vp.cov is None else np.asarray(vp.cov)
        for pose in poses:
            y.append(pose.to_local(vp.position))
            blocks.append(pose.cov_to_local(cov))
    H, y = np.concatenate(H), np.concatenate(y)
    C = np.zeros((len(y), len(y)))
    for i, block in enumerate(blocks):
        C[3 * i:3 * i + 3, 3 * i:3 * i + 3] = block
    gain = promp.cov @ H.T @ np.linalg.inv(H @ promp.cov @ H.T + C)
    return ProMP(
        promp.basis,
        promp.mean + gain @ (y - H @ promp.mean),
        promp.cov - gain @ H @ promp.cov,
        promp.noise_var,
    )


def assert_matches(got, want):
    np.testing.assert_allclose(got[0], want[0], atol=1e-10)
    np.testing.assert_allclose(got[1], want[1], rtol=1e-8, atol=1e-14)


def test_predictions_follow_the_phase_values_not_the_array(model, scene):
    poses = model.frame_poses(scene)
    z = np.linspace(0.0, 1.0, 23)
    first = model.predict(scene, z)
    assert_matches(first, dense_prediction(model.promp, poses, z))
    z[5] = 0.77  # the same array, changed in place: a different phase set
    moved = model.predict(scene, z)
    assert_matches(moved, dense_prediction(model.promp, poses, z))
    assert np.abs(moved[0][5] - first[0][5]).max() > 1e-3
    np.testing.assert_array_equal(moved[0][:5], first[0][:5])
    for bad, match in ((1.5, r'\[0, 1\]'), (np.nan, 'not finite'), (-1e-9, r'\[0, 1\]')):
        z[5] = bad
        with pytest.raises(PhaseError, match=match):
            model.predict(scene, z)
    z[5] = 0.77
    for same in (z.tolist(), z.astype('>f8'), z[::-1][::-1], tuple(z), np.repeat(z, 2)[::2]):
        assert_matches(model.predict(scene, same), moved)
    with pytest.raises(PhaseError, match='1-D'):
        model.predict(scene, z[:, None])
    single = model.predict(scene, 0.4)
    assert_matches(single, dense_prediction(model.promp, poses, [0.4]))


def test_cached_information_is_per_model_component_and_phase_set(model, scene):
    rng = np.random.default_rng(1)
    wide = ProMP(model.basis, model.promp.mean + rng.normal(0, 0.01, model.promp.n_weights),
                 4.0 * model.promp.cov, 2.0 * model.promp.noise_var)
    mixture = TPProMP([model.promp, wide], [0.4, 0.6], model.frames, model.object_names, 3,
                      model.duration)
    z1, z2 = np.linspace(0, 1, 23), np.linspace(0, 1, 100)
    scenes = [scene, other_scene(scene, 2)]
    for s in scenes + scenes[::-1]:
        for z in (z1, z2, z1):
            modes = mixture.predict_modes(s, z)
            assert [m.weight for m in modes] == [0.6, 0.4]
            for mode, promp in zip(modes, (wide, model.promp)):
                want = dense_prediction(promp, mixture.frame_poses(s), z)
                assert_matches((mode.mean, mode.cov), want)
    poses = mixture.frame_poses(scene)
    assert_matches(mixture.predict(scene, z1), dense_prediction(wide, poses, z1))
    before = model.predict(scene, z1)
    vp = ViaPoint(0.5, before[0][11] + [0.02, -0.01, 0.0], std=0.005)
    conditioned = model.condition(scene, [vp])
    assert conditioned._information == {}
    dense = dense_condition(model.promp, model.frame_poses(scene), [vp])
    assert_matches(conditioned.predict(scene, z1), dense_prediction(dense, poses, z1))
    np.testing.assert_array_equal(model.predict(scene, z1)[0], before[0])  # the model's own cache
    np.testing.assert_array_equal(model.predict(scene, z1)[1], before[1])
    for n in range(2 * CACHE_SIZE + 3):  # more phase sets than kept: the oldest go
        mixture.predict(scene, np.linspace(0, 1, 5 + n))
    assert len(mixture._information) <= CACHE_SIZE * mixture.n_components
    assert_matches(mixture.predict(scene, z1), dense_prediction(wide, poses, z1))


def test_repeated_and_chained_conditioning_equal_the_dense_kalman_update(model, scene):
    z = np.linspace(0, 1, 40)
    mid = model.predict(scene, [0.5])[0][0]
    cases = [
        (scene, [ViaPoint(0.5, mid + [0.02, 0.0, 0.01], std=0.01)]),
        (other_scene(scene, 4), [ViaPoint(0.5, mid - [0.01, 0.03, 0.0], std=0.002)]),  # H cov kept
        (scene, [ViaPoint(0.5, mid, cov=np.diag([1e-4, 4e-4, 1e-5]))]),
        (scene, [ViaPoint(0.3, mid, std=0.01)]),  # another phase, as many via-points
        (scene, [ViaPoint(0.2, mid, std=0.01), ViaPoint(0.9, mid + 0.05, std=0.02)]),
    ]
    for s, vias in cases:
        poses = model.frame_poses(s)
        dense = dense_condition(model.promp, poses, vias)
        assert_matches(model.condition(s, vias).predict(s, z), dense_prediction(dense, poses, z))
    s, first = cases[0]
    second = [ViaPoint(0.8, mid + [0.0, 0.04, 0.0], std=0.01)]
    twice = model.condition(s, first).condition(s, second)
    poses = model.frame_poses(s)
    dense = dense_condition(model.promp, poses, first + second)
    assert_matches(twice.predict(s, z), dense_prediction(dense, poses, z))
    assert twice.summary['conditioned_on'] == 2


def test_conditioned_model_keeps_the_models_layout(model, scene):
    vp = ViaPoint(0.3, model.predict(scene, [0.3])[0][0], std=0.01)
    conditioned = model.condition(scene, [vp])
    for attribute in ('frames', 'object_names', 'dim', 'duration', 'up', 'frame_set'):
        assert getattr(conditioned, attribute) == getattr(model, attribute)
    assert conditioned.mixture_weights.tolist() == [1.0]
    assert conditioned.components[0] is not model.promp
    assert {k: v for k, v in conditioned.summary.items() if k != 'conditioned_on'} == model.summary


def test_mixture_weights_are_checked_as_np_isclose_checks_them(model):
    args = (model.frames, model.object_names, 3, model.duration)
    promps = [model.promp, model.promp]
    for weights in ([0.5, 0.5 - 9e-6], [0.5, 0.5 + 1e-5], [0.25, 0.75]):
        assert np.isclose(sum(weights), 1.0)
        TPProMP(promps, weights, *args)
    for weights in ([0.5, 0.5 - 2e-5], [0.5, np.nan], [1.0], [0.5, 0.5, 0.0]):
        with pytest.raises(TPProMPError, match='mixture weights summing to 1'):
            TPProMP(promps, weights, *args)


def test_scene_checks_are_those_of_check_frame_poses(model, scene):
    far = {**scene, 'object_b': RigidTransform(b=[2e6, 0.0, 0.0])}
    near = {**scene, 'object_b': RigidTransform(b=[-1e6, 0.0, 0.0])}  # the limit is accepted
    bad_scenes = [
        far,
        {'object_a': scene['object_a']},
        {**scene, 'object_b': (np.eye(3), np.zeros(3))},
        list(scene.values()),
        {**scene, 'object_a': None},
    ]
    for bad in bad_scenes:
        with pytest.raises((FrameError, RangeError)) as want:
            check_frame_poses(bad, model.object_names, 'object poses')
        for call in (
            lambda: model.predict(bad, [0.5]),
            lambda: model.condition(bad, [ViaPoint(0.5, [0.5, 0, 0.2], std=0.01)]),
        ):
            with pytest.raises(type(want.value)) as got:
                call()
            assert str(got.value) == str(want.value)
    want = dense_prediction(model.promp, model.frame_poses(near), [0.5])
    assert_matches(model.predict(near, [0.5]), want)


def test_via_point_phases_are_checked_as_before(model, scene):
    position = model.predict(scene, [0.5])[0][0]
    want = model.condition(scene, [ViaPoint(0.5, position, std=0.01)]).predict(scene, [0.5])
    for same in (np.float64(0.5), np.float32(0.5), np.array(0.5), '0.5'):
        got = model.condition(scene, [ViaPoint(same, position, std=0.01)]).predict(scene, [0.5])
        assert_matches(got, want)
    for bad, match in ((1.5, r'\[0, 1\]'), (np.nan, 'not finite'), (-0.1, r'\[0, 1\]'),
                       ([0.5], '1-D'), (np.inf, 'not finite')):
        with pytest.raises(PhaseError, match='via-point 0 phase: .*' + match):
            model.condition(scene, [ViaPoint(bad, position, std=0.01)])
    for std in (np.nan, np.inf):  # ViaPoint itself rejects finite stds out of range
        with pytest.raises(CovarianceError, match='std must be a positive number'):
            model.condition(scene, [ViaPoint(0.5, position, std=std)])


def test_closed_form_inverse_of_symmetric_3x3_matrices():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((7, 5, 3, 3))
    S = A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(3)
    packed = np.moveaxis(S[..., [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]], -1, 0)  # (6, 7, 5)
    full = np.moveaxis(tppromp_module._inverse_sym3(packed, full=True), 0, -1).reshape(7, 5, 3, 3)
    np.testing.assert_allclose(full, np.linalg.inv(S), rtol=1e-9, atol=1e-12)
    assert np.array_equal(full, np.swapaxes(full, -1, -2))
    np.testing.assert_array_equal(
        np.moveaxis(tppromp_module._inverse_sym3(packed), 0, -1),
        full[..., [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]],
    )
    packed[:, 3, 2] = [1.0, 1.0, 0.0, 1.0, 0.0, 1.0]  # rank 2
    with pytest.raises(CovarianceError, match='singular'):
        tppromp_module._inverse_sym3(packed)
