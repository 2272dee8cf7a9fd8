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

"""Rigid transforms and quaternions (x, y, z, w)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tp_promp_ros.core.errors import FrameError, TPProMPError
from tp_promp_ros.core.frames import (matrix_to_quat, quat_left_matrix, quat_multiply,
                                      quat_to_matrix, RigidTransform)


def random_quat(rng):
    q = rng.standard_normal(4)
    return q / np.linalg.norm(q)


def test_quaternion_matrix_round_trip_and_known_rotation():
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = random_quat(rng)
        q2 = matrix_to_quat(quat_to_matrix(q))
        assert min(np.abs(q2 - q).max(), np.abs(q2 + q).max()) < 1e-12
    # 90 degrees about z, (x, y, z, w) order: x axis -> y axis
    q = [0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)]
    np.testing.assert_allclose(quat_to_matrix(q) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_the_rotation_matrix_is_scipys_to_rounding_and_the_quaternion_on_every_branch():
    """Compare with SciPy's Rotation (the former implementation); all four Shepperd branches."""
    rng = np.random.default_rng(3)
    for _ in range(500):
        q = random_quat(rng)
        assert np.abs(quat_to_matrix(q) - Rotation.from_quat(q).as_matrix()).max() < 2e-15
        w = Rotation.from_matrix(quat_to_matrix(q)).as_quat()
        assert np.abs(matrix_to_quat(quat_to_matrix(q)) - w * np.sign(w[3])).max() < 1e-15
    for R in (np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])):
        q = matrix_to_quat(R)
        assert np.linalg.norm(q) == pytest.approx(1.0) and q[3] >= 0
        np.testing.assert_allclose(quat_to_matrix(q), R, atol=1e-15)


def test_quaternion_product_matches_rotation_composition_and_left_matrix():
    rng = np.random.default_rng(1)
    q, p = random_quat(rng), random_quat(rng)
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(q, p)),
                               quat_to_matrix(q) @ quat_to_matrix(p), atol=1e-12)
    np.testing.assert_allclose(quat_left_matrix(q) @ p, quat_multiply(q, p), atol=1e-15)
    L = quat_left_matrix(q)
    np.testing.assert_allclose(L.T @ L, np.eye(4), atol=1e-12)


def test_points_and_covariances_round_trip_and_paper_convention():
    rng = np.random.default_rng(2)
    T = RigidTransform.from_pose([0.5, -0.2, 0.1], random_quat(rng))
    x = rng.standard_normal((7, 3))
    # A^T (x - b) per row
    np.testing.assert_allclose(T.to_local(x), (x - T.b) @ T.A, atol=1e-15)
    np.testing.assert_allclose(T.to_world(T.to_local(x)), x, atol=1e-14)
    S = np.cov(rng.standard_normal((3, 20)))
    np.testing.assert_allclose(T.cov_to_world(T.cov_to_local(S)), S, atol=1e-14)
    np.testing.assert_allclose(np.linalg.eigvalsh(T.cov_to_local(S)), np.linalg.eigvalsh(S),
                               atol=1e-14)
    assert not T.A.flags.writeable and not T.b.flags.writeable


def test_matrix_pose_inverse_and_composition():
    rng = np.random.default_rng(3)
    T1 = RigidTransform.from_pose(rng.standard_normal(3), random_quat(rng))
    T2 = RigidTransform.from_matrix(
        RigidTransform.from_pose(rng.standard_normal(3), random_quat(rng)).matrix())
    np.testing.assert_allclose((T1 @ T2).matrix(), T1.matrix() @ T2.matrix(), atol=1e-14)
    np.testing.assert_allclose((T1 @ T1.inverse()).matrix(), np.eye(4), atol=1e-14)
    x = rng.standard_normal(3)
    np.testing.assert_allclose(T1.inverse().to_world(x), T1.to_local(x), atol=1e-14)


def test_state_map_for_seven_dimensional_states():
    rng = np.random.default_rng(4)
    T = RigidTransform.from_pose(rng.standard_normal(3), random_quat(rng))
    q_local = random_quat(rng)
    M, c = T.state_map(7)
    world = M @ np.concatenate([[0.1, 0.2, 0.3], q_local]) + c
    np.testing.assert_allclose(world[:3], T.to_world([0.1, 0.2, 0.3]), atol=1e-14)
    np.testing.assert_allclose(world[3:], quat_multiply(T.quaternion, q_local), atol=1e-14)
    np.testing.assert_allclose(M.T @ M, np.eye(7), atol=1e-12)
    with pytest.raises(FrameError, match='dimension must be 3'):
        T.state_map(6)


@pytest.mark.parametrize('A, match', [
    (np.diag([1.0, 1.0, -1.0]), 'reflection'),
    (np.diag([1.0, 2.0, 1.0]), 'not orthonormal'),
    (np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]]), 'not orthonormal'),
    (np.eye(2), 'must be 3x3'),
    (np.full((3, 3), np.nan), 'not finite'),
])
def test_rejects_non_rigid_rotations(A, match):
    with pytest.raises(FrameError, match=match):
        RigidTransform(A, [0, 0, 0], name='cup')
    assert issubclass(FrameError, TPProMPError)


def test_rejects_bad_quaternions_and_matrices():
    with pytest.raises(FrameError, match='norm 2'):
        RigidTransform.from_pose([0, 0, 0], [0, 0, 0, 2.0], name='cup')
    with pytest.raises(FrameError, match=r'shape \(4,\)'):
        RigidTransform.from_pose([0, 0, 0], [0, 0, 1.0], name='cup')
    bad = np.eye(4)
    bad[3, 0] = 1.0
    with pytest.raises(FrameError, match='last row'):
        RigidTransform.from_matrix(bad)


def test_a_nearly_orthonormal_rotation_becomes_the_nearest_rotation():
    rng = np.random.default_rng(4)
    exact = quat_to_matrix(random_quat(rng))
    assert np.array_equal(RigidTransform(exact).A, exact)  # rotations to rounding: kept as given
    given = exact + rng.uniform(-2e-7, 2e-7, (3, 3))
    assert np.abs(given.T @ given - np.eye(3)).max() > 1e-8
    A = RigidTransform(given, [0.1, 0.2, 0.3]).A
    np.testing.assert_allclose(A.T @ A, np.eye(3), rtol=0, atol=1e-14)
    assert np.linalg.det(A) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(A, exact, rtol=0, atol=1e-6)
    u, _, vt = np.linalg.svd(given)
    np.testing.assert_allclose(A, u @ vt, rtol=0, atol=1e-15)  # the polar factor of what was given
    assert not A.flags.writeable
