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

"""TP-ProMP: frame stacking, fused prediction and its fast paths, via-points, files, bad input."""

import os

import numpy as np
import pytest

from tp_promp_ros.core import (
    Basis,
    CovarianceError,
    Demo,
    DemoError,
    FrameError,
    ModelFileError,
    PhaseError,
    ProMP,
    RigidTransform,
    TPProMP,
    TPProMPError,
    ViaPoint,
)
from tp_promp_ros.core import fuse_frames
from tp_promp_ros.core import model_file
from tp_promp_ros.core.demos import check_frame_poses
from tp_promp_ros.core.errors import RangeError
from tp_promp_ros.core.fusion import (
    fuse_positions, gain_product, inverse_spd, product_of_gaussians, to_world,
)
from tp_promp_ros.core.model_file import load_model, save_model
from tp_promp_ros.datasets.synthetic import extrapolation_split_with_truth, pick_and_place

Z = np.linspace(0, 1, 100)


@pytest.fixture(scope='module')
def demos():
    return pick_and_place(8, seed=11)


@pytest.fixture(scope='module')
def model(demos):
    return TPProMP.fit(demos)


@pytest.fixture(scope='module')
def scene():
    _, test, _ = extrapolation_split_with_truth(seed=3)
    return test.frames


def moved(pose, G):
    return RigidTransform(G.A @ pose.A, G.A @ pose.b + G.b)


def test_prediction_shapes_and_spd_covariances(model, scene):
    mean, cov = model.predict(scene, Z)
    assert mean.shape == (100, 3) and cov.shape == (100, 3, 3)
    assert np.array_equal(cov, np.swapaxes(cov, 1, 2))
    assert np.linalg.eigvalsh(cov).min() > 0
    assert model.frame_names == ('object_a', 'object_b') and model.dim == 3
    assert model.summary['n_demos'] == 8 and model.summary['learner'] == 'em'


def test_prediction_is_the_product_of_the_frames_gaussians(model, scene):
    means, covs = model.predict_frames(scene, Z[::10])
    mean, cov = model.predict(scene, Z[::10])
    for t in range(len(mean)):
        precisions = [np.linalg.inv(c) for c in covs[t]]
        want_cov = np.linalg.inv(sum(precisions))
        np.testing.assert_allclose(cov[t], want_cov, rtol=1e-8, atol=1e-14)
        np.testing.assert_allclose(
            mean[t], want_cov @ sum(P @ m for P, m in zip(precisions, means[t])), atol=1e-10
        )


def test_prediction_follows_every_scene_and_phase_set(model, scene):
    """Each scene and phase set gives the product of the frames' Gaussians (fuse_frames)."""
    rng = np.random.default_rng(5)
    other = {
        n: RigidTransform.from_pose(p.b + rng.normal(0, 0.1, 3), [0, 0, np.sin(0.4), np.cos(0.4)])
        for n, p in scene.items()
    }
    for s, z in [
        (scene, Z),
        (other, Z),
        (scene, Z[:23]),
        (other, np.linspace(0, 1, 23)),
        (scene, Z),
    ]:
        mean, cov = model.predict(s, z)
        want_mean, want_cov = fuse_frames(*model.predict_frames(s, z), 3)
        np.testing.assert_allclose(mean, want_mean, atol=1e-10)
        np.testing.assert_allclose(cov, want_cov, rtol=1e-9, atol=1e-16)
        assert np.array_equal(cov, np.swapaxes(cov, 1, 2))


def test_condition_then_predict_equals_the_dense_kalman_update(model, scene):
    """
    Conditioned model predicts as a ProMP built from the dense update.

    The conditioned model leaves its cov unformed.
    """
    vp = ViaPoint(
        phase=0.45, position=model.predict(scene, [0.45])[0][0] + [0.01, 0.02, -0.01], std=0.004
    )
    promp = model.promp
    poses = [scene[n] for n in model.frame_names]
    y = np.concatenate([p.to_local(vp.position) for p in poses])
    C = np.zeros((6, 6))
    for r, p in enumerate(poses):
        C[3 * r:3 * r + 3, 3 * r:3 * r + 3] = p.cov_to_local(vp.std ** 2 * np.eye(3))
    H = np.kron(np.eye(6), model.basis([vp.phase]))
    gain = promp.cov @ H.T @ np.linalg.inv(H @ promp.cov @ H.T + C)
    dense = ProMP(
        model.basis,
        promp.mean + gain @ (y - H @ promp.mean),
        promp.cov - gain @ H @ promp.cov,
        promp.noise_var,
    )
    want = TPProMP([dense], [1.0], model.frames, model.object_names, 3, model.duration)
    got = model.condition(scene, [vp])
    for a, b in zip(got.predict(scene, Z), want.predict(scene, Z)):
        np.testing.assert_allclose(a, b, atol=1e-10)


def test_start_follows_object_a_and_end_follows_object_b(model, scene):
    """The start is tight in A's frame, the end in B's: the fused mean must follow each object."""
    mean, _ = model.predict(scene, [0.0, 1.0])
    means, _ = model.predict_frames(scene, [0.0, 1.0])
    assert np.linalg.norm(mean[0] - means[0, 0]) < 0.01  # object_a's frame decides the start
    assert np.linalg.norm(mean[1] - means[1, 1]) < 0.01  # object_b's frame decides the end


def test_conditioning_passes_through_the_via_point(model, scene):
    mean, _ = model.predict(scene, Z)
    target = mean[40] + np.array([0.03, -0.02, 0.01])
    std = 0.005
    cond = model.condition(scene, [ViaPoint(phase=Z[40], position=target, std=std)])
    c_mean, c_cov = cond.predict(scene, Z)
    assert np.linalg.norm(c_mean[40] - target) < 3 * std
    assert np.sqrt(np.linalg.eigvalsh(c_cov[40]).max()) <= std
    # the original model is untouched
    np.testing.assert_array_equal(model.predict(scene, Z)[0], mean)
    assert cond.summary['conditioned_on'] == 1


def test_several_via_points_and_a_full_covariance(model, scene):
    mean, _ = model.predict(scene, Z)
    cov = np.diag([1e-5, 4e-5, 1e-5])
    vps = [ViaPoint(phase=0.3, position=mean[30] + [0, 0.02, 0], cov=cov),
           ViaPoint(phase=0.8, position=mean[80] - [0.02, 0, 0], std=0.004)]
    c_mean, _ = model.condition(scene, vps).predict(scene, Z)
    assert np.linalg.norm(c_mean[30] - vps[0].position) < 3 * np.sqrt(4e-5)
    assert np.linalg.norm(c_mean[80] - vps[1].position) < 3 * 0.004


def test_single_identity_frame_equals_plain_promp(demos):
    basis = Basis(n_rbf=11, poly_order=2)
    tp = TPProMP.fit_global(demos, basis=basis)
    plain = ProMP.fit([(d.phase, d.states) for d in demos], basis)
    mean, cov = tp.predict({'world': RigidTransform()}, Z)
    p_mean, p_cov = plain.marginal(Z)
    np.testing.assert_allclose(mean, p_mean, atol=1e-12)
    np.testing.assert_allclose(cov, p_cov, atol=1e-12)


def test_moving_the_whole_scene_moves_the_prediction(demos, model, scene):
    G = RigidTransform.from_pose(
        [0.3, -1.2, 0.4], [0.1, -0.3, 0.5, 0.8] / np.linalg.norm([0.1, -0.3, 0.5, 0.8])
    )
    moved_demos = [
        Demo(d.times, G.to_world(d.states), {n: moved(p, G) for n, p in d.frames.items()}, d.name)
        for d in demos
    ]
    moved_model = TPProMP.fit(moved_demos)
    mean, cov = model.predict(scene, Z)
    m_mean, m_cov = moved_model.predict({n: moved(p, G) for n, p in scene.items()}, Z)
    np.testing.assert_allclose(m_mean, G.to_world(mean), atol=1e-9)
    np.testing.assert_allclose(m_cov, G.A @ cov @ G.A.T, atol=1e-12)


def test_em_objective_never_decreases_on_stacked_frames(demos):
    m = TPProMP.fit(demos[:5], basis=Basis(n_rbf=9, poly_order=3), max_iter=15, tol=0.0)
    obj = np.array(m.summary['objective'])
    assert len(obj) == 15
    assert np.diff(obj).min() >= -1e-9 * abs(obj[-1])


def test_ridge_and_em_learn_the_same_per_frame_mean(demos, model, scene):
    """
    Ridge and EM learn the same per-frame mean.

    EM's mean is the average of the demos' posterior means, which sit next to their ridge
    weights.
    """
    ridge = TPProMP.fit(demos, learner='ridge')
    assert ridge.summary['learner'] == 'ridge'
    np.testing.assert_allclose(
        ridge.predict_frames(scene, Z)[0], model.predict_frames(scene, Z)[0], atol=2e-3
    )


# -- model files --------------------------------------------------------------------

def test_save_load_predict_identical(tmp_path, model, scene):
    path = save_model(model, tmp_path / 'model.npz')
    loaded = load_model(path, TPProMP)
    a_mean, a_cov = model.predict(scene, Z)
    b_mean, b_cov = loaded.predict(scene, Z)
    np.testing.assert_allclose(b_mean, a_mean, atol=1e-12, rtol=0)
    np.testing.assert_allclose(b_cov, a_cov, atol=1e-12, rtol=0)
    assert loaded.frame_names == model.frame_names and loaded.duration == model.duration
    assert loaded.basis == model.basis and loaded.summary['demos'] == model.summary['demos']
    assert os.listdir(tmp_path) == ['model.npz']  # no temp file left behind


def test_truncated_corrupt_and_wrong_version_files_raise(tmp_path, model):
    good = tmp_path / 'good.npz'
    save_model(model, good)
    data = good.read_bytes()
    (tmp_path / 'truncated.npz').write_bytes(data[:len(data) // 2])
    (tmp_path / 'garbage.npz').write_bytes(b'not a model at all')
    flipped = bytearray(data)
    flipped[len(flipped) // 3:len(flipped) // 3 + 64] = b'\x00' * 64
    (tmp_path / 'flipped.npz').write_bytes(bytes(flipped))
    for name in ('truncated.npz', 'garbage.npz', 'flipped.npz', 'missing.npz'):
        with pytest.raises(ModelFileError, match=name):
            load_model(tmp_path / name, TPProMP)
    np.savez(
        tmp_path / 'v99.npz',
        meta=np.array('{"format": "tp_promp_ros.model", "version": 99}'),
        mean_w=np.zeros(1),
        cov_w=np.zeros((1, 1)),
        noise_var=np.ones(1),
    )
    with pytest.raises(ModelFileError, match='version 99 is not supported'):
        load_model(tmp_path / 'v99.npz', TPProMP)
    with np.load(good) as z:
        parts = {k: z[k] for k in z.files}
    np.savez(tmp_path / 'shapes.npz', **{**parts, 'cov_w': parts['cov_w'][:-1, :-1]})
    with pytest.raises(
        ModelFileError, match=r'cov_w: shape \(0, 149, 150\), expected \(1, 150, 150\)'
    ):
        load_model(tmp_path / 'shapes.npz', TPProMP)


def test_failed_save_keeps_the_previous_file(tmp_path, model, demos, monkeypatch):
    path = tmp_path / 'model.npz'
    save_model(model, path)
    before = path.read_bytes()

    def broken_write(f, arrays):
        f.write(b'partial')
        raise OSError('disk full')

    monkeypatch.setattr(model_file, '_write_npz', broken_write)
    with pytest.raises(OSError, match='disk full'):
        save_model(TPProMP.fit(demos[:3]), path)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ['model.npz']


# -- bad input ----------------------------------------------------------------------

def make_demo(name='d', T=20, frames=None, **override):
    t = np.linspace(0, 2, T)
    args = dict(
        times=t,
        states=np.stack([t, t**2, np.sin(t)], 1),
        frames={'cup': RigidTransform()} if frames is None else frames,
        name=name,
    )
    args.update(override)
    return Demo(**args)


@pytest.mark.parametrize(
    'override, field, text',
    [
        (dict(states=np.full((20, 3), np.nan)), 'states', 'NaN or inf at sample 0'),
        (dict(states=np.zeros((20, 2))), 'states', r'expected shape \(T, 3\)'),
        (dict(states=np.zeros((19, 3))), 'states', '19 samples but 20 times'),
        (
            dict(times=np.r_[np.linspace(0, 1, 10), np.linspace(0.9, 2, 10)]),
            'times',
            r'decreasing at index 10 \(1 -> 0.9 s',
        ),
        (dict(times=np.full(20, np.inf)), 'times', 'not finite'),
        (dict(times=np.arange(3.0), states=np.zeros((3, 3))), 'times', 'at least 5'),
        (dict(times=np.zeros(0), states=np.zeros((0, 3))), 'times', '0 samples, need at least 5'),
        # stamps reversed: said so, not as a negative duration
        (dict(times=np.linspace(2, 0, 20)), 'times', r'decreasing at index 1'),
        (
            dict(states=np.c_[np.zeros((20, 3)), np.tile([0, 0, 0, 2.0], (20, 1))]),
            'states',
            'norm 2',
        ),
    ],
)
def test_bad_demo_fields_name_the_demo_and_field(override, field, text):
    with pytest.raises(DemoError, match=text) as info:
        make_demo(name='bag_07', **override)
    assert info.value.demo == 'bag_07' and info.value.field == field
    assert "demo 'bag_07'" in str(info.value)


def test_bad_training_sets_raise_specific_errors():
    with pytest.raises(TPProMPError, match='at least 2 demonstrations, got 1'):
        TPProMP.fit([make_demo()])
    with pytest.raises(FrameError, match="demo 'd2': frames .*'plate'.* differ"):
        TPProMP.fit([make_demo('d1'), make_demo('d2', frames={'plate': RigidTransform()})])
    with pytest.raises(FrameError, match='has no task frames'):
        TPProMP.fit([make_demo('d1', frames={}), make_demo('d2', frames={})])
    with pytest.raises(DemoError, match="demo 'd2'.*dimension 7"):
        q = np.tile([0, 0, 0, 1.0], (20, 1))
        TPProMP.fit([make_demo('d1'), make_demo('d2', states=np.c_[np.zeros((20, 3)), q])])


def test_bad_prediction_and_conditioning_input(model, scene):
    with pytest.raises(FrameError, match=r"missing frame\(s\) \['object_b'\]"):
        model.predict({'object_a': scene['object_a']}, Z)
    with pytest.raises(PhaseError, match='phases: none given; a prediction needs one phase'):
        model.predict(scene, [])
    at = [0.5, 0, 0.2]
    for vias, message in [
            (ViaPoint(0.5, at, std=0.01), 'via_points must be a sequence of ViaPoint, got one'),
            ([(0.5, at)], 'via-point 0 is a tuple, expected a ViaPoint'),
            ([ViaPoint(0.5, 'abc', std=0.01)],
             "via-point 0 position: expected 3 finite numbers, got 'abc'"),
            ([ViaPoint(0.5, at, std=[0.01, 0.02, 0.03])],
             r'via-point 0 position: std must be one number \(m\), got \[0.01, 0.02, 0.03\]')]:
        with pytest.raises(TPProMPError, match=message):
            model.condition(scene, vias)
    for component in (1, -1, 0.5):
        with pytest.raises(TPProMPError, match=r'component must be an index 0 \.\. 0 of the '
                                               rf'mixture, got {component}'):
            model.predict_frames(scene, Z, component)
    with pytest.raises(TPProMPError, match=r'basis must be a Basis \(e.g. Basis\(n_rbf=10\)\), '
                                           'got 10'):
        TPProMP.fit([make_demo('d1'), make_demo('d2')], basis=10)
    for count in (0, -1, 2.5, True):
        with pytest.raises(TPProMPError, match=rf'n_components must be an int >= 1 \(or None: '
                                               rf'chosen\), got {count}'):
            TPProMP.fit([make_demo('d1'), make_demo('d2')], n_components=count)
    with pytest.raises(PhaseError, match=r'\[0, 1\]'):
        model.predict(scene, [0.5, 1.5])
    # not numbers (were numpy's ValueError / TypeError), and True is no phase 1
    for phases in ('abc', [0.1, 'x'], [1j], {'a': 1}, [[0.1], [0.2, 0.3]], [True, False]):
        with pytest.raises(PhaseError, match=r'^phases: expected real numbers in \[0, 1\], got '):
            model.predict(scene, phases)
    for phase in ('abc', True):
        with pytest.raises(PhaseError, match=r'^via-point 0 phase: expected real numbers'):
            model.condition(scene, [ViaPoint(phase, [0.5, 0, 0.2], std=0.01)])
    with pytest.raises(FrameError, match='not orthonormal'):
        model.predict({**scene, 'object_b': RigidTransform(np.diag([1, 1, 1.5]), [0, 0, 0])}, Z)
    with pytest.raises(CovarianceError, match='singular or not positive definite'):
        model.condition(scene, [ViaPoint(0.5, [0.5, 0, 0.2], cov=np.diag([1e-4, 0.0, 1e-4]))])
    with pytest.raises(CovarianceError, match='exactly one'):
        model.condition(scene, [ViaPoint(0.5, [0.5, 0, 0.2])])
    with pytest.raises(PhaseError, match='via-point 0 phase'):
        model.condition(scene, [ViaPoint(-0.1, [0.5, 0, 0.2], std=0.01)])
    with pytest.raises(TPProMPError, match='via-point 0 position: expected 3 finite'):
        model.condition(scene, [ViaPoint(0.5, [0.5, np.nan, 0.2], std=0.01)])
    with pytest.raises(TPProMPError, match='position-only'):
        model.condition(
            scene,
            [
                ViaPoint(
                    0.5, [0.5, 0, 0.2], std=0.01, orientation=[0, 0, 0, 1], orientation_std=0.1
                )
            ],
        )


def test_fusing_a_singular_covariance_raises():
    covs = np.tile(np.diag([1.0, 1.0, 1e-3]), (2, 2, 1, 1))  # (T, R, 3, 3)
    _, cov = fuse_frames(np.zeros((2, 2, 3)), covs, 3)
    np.testing.assert_allclose(cov[0], np.diag([0.5, 0.5, 5e-4]))
    covs[0, 1, 2, 2] = 0.0
    with pytest.raises(CovarianceError, match='singular'):
        fuse_frames(np.zeros((2, 2, 3)), covs, 3)
    with pytest.raises(CovarianceError, match='product of Gaussians: not positive definite'):
        fuse_frames(np.zeros((2, 2, 7)), np.zeros((2, 2, 7, 7)), 7)


def test_product_of_identical_gaussians_keeps_the_mean_and_halves_the_covariance():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((5, 3, 3))
    cov = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(3)
    mean = rng.standard_normal((5, 3))
    precision = np.linalg.inv(cov)
    f_mean, f_cov = product_of_gaussians(np.stack([mean, mean], 1),
                                         np.stack([precision, precision], 1))
    np.testing.assert_allclose(f_mean, mean, atol=1e-12)
    np.testing.assert_allclose(f_cov, cov / 2, atol=1e-12)


@pytest.mark.parametrize('R', [1, 2, 3])
def test_the_gain_product_is_the_product_of_gaussians(R):
    rng = np.random.default_rng(R)
    A = rng.standard_normal((5, R, 7, 7))
    covs = A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(7)
    means = rng.standard_normal((5, R, 7))
    want_mean, want_cov = product_of_gaussians(means, np.linalg.inv(covs))
    mean, cov = gain_product(means, covs)
    np.testing.assert_allclose(mean, want_mean, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(cov, want_cov, rtol=1e-10, atol=1e-12)
    assert np.array_equal(cov, np.swapaxes(cov, -1, -2))
    with pytest.raises(CovarianceError, match='singular'):
        gain_product(np.zeros((1, 2, 7)), np.zeros((1, 2, 7, 7)))


def test_a_7d_plan_fuses_its_frames_as_the_precisions_do(demos, scene):
    # PredictionPlan._fused for 7-D states (gain_product) against fuse_frames' information form
    def turning(demo):  # a quaternion turning 0.6 rad about z along the demo
        half = 0.3 * demo.phase[:, None]
        q = np.hstack([np.zeros((len(half), 2)), np.sin(half), np.cos(half)])
        return Demo(demo.times, np.hstack([demo.states, q]), demo.frames, demo.name)

    model = TPProMP.fit([turning(d) for d in demos], n_components=2)
    plan = model.at_phases(Z)
    for c, mode in enumerate(model.predict_modes(scene, Z)):
        want_mean, want_cov = fuse_frames(*plan.predict_frames(scene, int(c)), 7)
        mean, cov = plan._fused(*model.state_maps(scene), c)
        np.testing.assert_allclose(mean, want_mean, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(cov, want_cov, rtol=1e-9, atol=1e-15)
        assert np.array_equal(cov, np.swapaxes(cov, -1, -2))
    assert 'precisions' not in vars(plan)  # a 7-D plan never inverts its covariances


# -- against the dense textbook formulas --------------------------------------------------
# The plan's marginals, the fast position fusion and the plan's conditioning must give what the
# dense formulas give (Phi = I kron psi^T as a matrix, explicit inverses), and reject what the
# full checks reject.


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
    psi = promp.basis(z)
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
        H.append(np.kron(np.eye(promp.n_dims), promp.basis([vp.phase])))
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


def test_mixture_modes_and_conditioned_models_equal_the_dense_formulas(model, scene):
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
    dense = dense_condition(model.promp, model.frame_poses(scene), [vp])
    assert_matches(conditioned.predict(scene, z1), dense_prediction(dense, poses, z1))
    np.testing.assert_array_equal(model.predict(scene, z1)[0], before[0])  # unchanged
    np.testing.assert_array_equal(model.predict(scene, z1)[1], before[1])


def test_repeated_and_chained_conditioning_equal_the_dense_kalman_update(model, scene):
    z = np.linspace(0, 1, 40)
    mid = model.predict(scene, [0.5])[0][0]
    cases = [
        (scene, [ViaPoint(0.5, mid + [0.02, 0.0, 0.01], std=0.01)]),
        (other_scene(scene, 4), [ViaPoint(0.5, mid - [0.01, 0.03, 0.0], std=0.002)]),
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
    assert set(vars(conditioned)) == set(vars(model))  # built without __init__: nothing missing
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


def test_closed_form_inverse_of_symmetric_3x3_matrices_equals_the_lapack_inverse():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((7, 5, 3, 3))
    S = A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(3)
    got = inverse_spd(S, 'test')
    np.testing.assert_allclose(got, np.linalg.inv(S), rtol=1e-9, atol=1e-12)
    assert np.array_equal(got, np.swapaxes(got, -1, -2))
    B = rng.standard_normal((4, 7, 7))
    S7 = B @ np.swapaxes(B, -1, -2) + 0.1 * np.eye(7)
    np.testing.assert_allclose(inverse_spd(S7, 'test'), np.linalg.inv(S7), rtol=1e-9)
    S[3, 2] = [[1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # rank 2
    with pytest.raises(CovarianceError, match='test: .*singular'):
        inverse_spd(S, 'test')
    # two negative eigenvalues: a positive determinant, yet no covariance
    for indefinite in (np.diag([-1.0, -2.0, 3.0]), np.diag([1.0, -2.0, -3.0])):
        S[3, 2] = indefinite
        assert np.linalg.det(indefinite) > 0
        with pytest.raises(CovarianceError, match='test: .*not positive definite'):
            inverse_spd(S, 'test')
    S7[1] = np.diag([1.0, 1.0, -1.0, -1.0, 1.0, 1.0, 1.0])
    with pytest.raises(CovarianceError, match='test: not positive definite'):
        inverse_spd(S7, 'test')


def test_fast_position_fusion_equals_the_product_of_the_world_gaussians(model, scene):
    plan = model.at_phases(np.linspace(0, 1, 23))
    for s in (scene, other_scene(scene, 3)):
        maps, offsets = model.state_maps(s)
        means, covs = to_world(maps, offsets, plan.means[0], plan.covs[0])
        want = product_of_gaussians(means, np.linalg.inv(covs))
        got = fuse_positions(maps, offsets, plan.information[0], plan.precisions[0])
        np.testing.assert_allclose(got[0], want[0], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(got[1], want[1], rtol=1e-10, atol=1e-18)


def test_a_plan_predicts_and_conditions_as_the_model(model, scene):
    z = np.linspace(0, 1, 23)
    plan = model.at_phases(z)
    mid = model.predict(scene, [0.5])[0][0]
    vias = [ViaPoint(0.5, mid + [0.02, -0.01, 0.0], std=0.01),
            ViaPoint(0.8, mid, cov=np.diag([1e-4, 4e-4, 1e-5]))]
    for s in (scene, other_scene(scene, 5)):
        for got, want in zip(plan.predict(s), model.predict(s, z)):
            np.testing.assert_array_equal(got, want)
        conditioned = plan.condition(s, vias)
        assert_matches(conditioned.predict(s), model.condition(s, vias).predict(s, z))
        assert conditioned.phases is plan.phases and plan.condition(s, vias[:1]).weights == [1.0]
        with pytest.raises(TPProMPError, match='conditioned already'):
            conditioned.condition(s, vias)
    for got, want in zip(plan.predict_frames(scene), model.predict_frames(scene, z)):
        np.testing.assert_array_equal(got, want)


def test_a_pose_given_as_a_nearly_orthonormal_matrix_fuses_as_the_dense_formula(model, scene):
    rng = np.random.default_rng(6)
    z = np.linspace(0, 1, 23)
    pose = scene['object_a']
    given = pose.A + rng.uniform(-5e-7, 5e-7, (3, 3))  # accepted, within ORTHONORMAL_TOL
    near = {**scene, 'object_a': RigidTransform(given, pose.b)}
    poses = model.frame_poses(near)
    assert_matches(model.predict(near, z), dense_prediction(model.promp, poses, z))
    vp = ViaPoint(0.5, model.predict(near, [0.5])[0][0] + 0.01, std=0.01)
    dense = dense_condition(model.promp, poses, [vp])
    assert_matches(model.condition(near, [vp]).predict(near, z), dense_prediction(dense, poses, z))


def test_a_conditioned_model_predicts_in_any_scene_with_that_scenes_frames(model, scene):
    z = np.linspace(0, 1, 23)
    vp = ViaPoint(0.5, model.predict(scene, [0.5])[0][0] + [0.02, -0.01, 0.0], std=0.01)
    conditioned = model.condition(scene, [vp])
    dense = dense_condition(model.promp, model.frame_poses(scene), [vp])
    want = dense_prediction(dense, model.frame_poses(scene), z)
    moved = {**scene, 'object_b': moved_pose(scene['object_b'])}
    copied = {n: RigidTransform(p.A, p.b) for n, p in scene.items()}  # equal, other objects
    others = [moved, other_scene(scene, 8)]
    for s in [scene, dict(scene), copied] + others + [scene]:
        got = conditioned.predict(s, z)
        assert_matches(got, dense_prediction(dense, model.frame_poses(s), z))
        if any(s is o for o in others):
            assert np.abs(got[0] - want[0]).max() > 1e-3  # another scene: its own maps


def moved_pose(pose):
    return RigidTransform(pose.A, pose.b + [0.05, 0.0, 0.0])


def test_conditioning_at_ever_new_phases_equals_the_dense_update(model, scene):
    z = np.linspace(0, 1, 23)
    poses = model.frame_poses(scene)
    mid = model.predict(scene, [0.5])[0][0]
    for n in range(11):
        vp = ViaPoint(0.1 + 0.8 * ((n * 0.618034) % 1.0), mid + [0.0, 0.02, 0.0], std=0.01)
        dense = dense_condition(model.promp, poses, [vp])
        assert_matches(model.condition(scene, [vp]).predict(scene, z),
                       dense_prediction(dense, poses, z))
