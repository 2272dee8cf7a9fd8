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
Task frames: rigid transforms (A, b) and quaternion helpers.

Conventions (the same as ROS): positions in metres, REP 103 axes, quaternions
stored as (x, y, z, w).  A frame pose (A, b) maps a point given in the frame to
the world, ``x = A x_local + b``; hence ``x_local = A^T (x - b)`` (TP-ProMP eq. 2).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .errors import FrameError

#: Tolerance on ``A^T A = I`` and ``det A = +1`` when a rotation is accepted.
ORTHONORMAL_TOL = 1e-6
#: A rotation further than this from ``A^T A = I`` is replaced by the nearest one.
SNAP_TOL = 1e-13
#: A quaternion whose norm is further than this from 1 is rejected, not normalised.
QUAT_NORM_TOL = 1e-3


def as_unit_quaternion(q: ArrayLike, what: str = 'quaternion') -> np.ndarray:
    """
    Check a unit quaternion and return it normalised.

    Parameters
    ----------
    q : array, shape (4,)
        Quaternion (x, y, z, w).
    what : str
        Name of the input, for the error message.

    Returns
    -------
    array, shape (4,)
        ``q / |q|``.

    Raises
    ------
    FrameError
        When q has the wrong shape, is not finite, or its norm is further
        than :data:`QUAT_NORM_TOL` from 1 (rejected rather than normalised).

    """
    q = np.asarray(q, dtype=float)
    if q.shape != (4,):
        raise FrameError(f'{what}: expected shape (4,) as (x, y, z, w), got {q.shape}')
    if not np.all(np.isfinite(q)):
        raise FrameError(f'{what}: not finite: {q.tolist()}')
    n = np.linalg.norm(q)
    if abs(n - 1.0) > QUAT_NORM_TOL:
        raise FrameError(f'{what}: norm {n:.6g} is not 1 (quaternions are (x, y, z, w))')
    return q / n


def quat_to_matrix(q: ArrayLike) -> np.ndarray:
    """
    Rotation matrix of a unit quaternion.

    Plain float arithmetic: it runs on every pose message a node takes, in about 1 us where
    scipy's ``Rotation`` takes about 15 us.

    Parameters
    ----------
    q : array, shape (4,)
        Unit quaternion (x, y, z, w); see :func:`as_unit_quaternion`.

    Returns
    -------
    array, shape (3, 3)
        The proper rotation matrix R with ``R v = q * v * q^-1``.

    """
    x, y, z, w = as_unit_quaternion(q).tolist()
    xx, yy, zz, ww = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.array([[xx - yy - zz + ww, 2.0 * (xy - zw), 2.0 * (xz + yw)],
                     [2.0 * (xy + zw), -xx + yy - zz + ww, 2.0 * (yz - xw)],
                     [2.0 * (xz - yw), 2.0 * (yz + xw), -xx - yy + zz + ww]])


def matrix_to_quat(A: ArrayLike) -> np.ndarray:
    """
    Return the unit quaternion of a rotation matrix, on the hemisphere w >= 0.

    Shepperd's method, kept by hand rather than scipy's ``Rotation.from_matrix``:
    the two differ in the last bits, and the frame-local quaternions' sign choice
    (:func:`.frame_sets.frame_trajectories`) can turn on those bits when quaternion
    entries tie, so predictions would move.

    Parameters
    ----------
    A : array, shape (3, 3)
        Rotation matrix.

    Returns
    -------
    array, shape (4,)
        Unit quaternion (x, y, z, w) with w >= 0.

    """
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(A, dtype=float).tolist()
    tr = a + e + i  # plain floats: about 2 us where numpy indexing takes about 10
    k = max(range(4), key=(tr, a, e, i).__getitem__)
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = ((h - f) / s, (c - g) / s, (d - b) / s, s / 4)
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + a - e - i)
        q = (s / 4, (b + d) / s, (c + g) / s, (h - f) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 - a + e - i)
        q = ((b + d) / s, s / 4, (f + h) / s, (c - g) / s)
    else:
        s = 2.0 * math.sqrt(1.0 - a - e + i)
        q = ((c + g) / s, (f + h) / s, s / 4, (d - b) / s)
    n = math.sqrt(sum(v * v for v in q)) * (1.0 if q[3] >= 0 else -1.0)
    return np.array([v / n for v in q])


def quat_left_matrix(q: ArrayLike) -> np.ndarray:
    """
    4x4 matrix L(q) with ``q * p = L(q) p`` for quaternions in (x, y, z, w) order.

    For a unit q, L(q) is orthogonal, so expressing an orientation in a frame,
    ``p = q_frame^-1 * q``, is the linear map ``L(q_frame)^T``.
    """
    x, y, z, w = np.asarray(q, dtype=float)
    return np.array(
        [
            [w, -z, y, x],
            [z, w, -x, y],
            [-y, x, w, z],
            [-x, -y, -z, w],
        ]
    )


def quat_multiply(q: ArrayLike, p: ArrayLike) -> np.ndarray:
    """Return the Hamilton product ``q * p`` of quaternions (x, y, z, w), broadcasting."""
    q = np.asarray(q, dtype=float)
    p = np.asarray(p, dtype=float)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    return np.stack(
        [
            qw * px + qx * pw + qy * pz - qz * py,
            qw * py - qx * pz + qy * pw + qz * px,
            qw * pz + qx * py - qy * px + qz * pw,
            qw * pw - qx * px - qy * py - qz * pz,
        ],
        axis=-1,
    )


class RigidTransform:
    """
    Pose (A, b) of a task frame in the world: ``x_world = A x_local + b``.

    ``A`` is a proper rotation (orthonormal, det +1); anything else raises
    :class:`FrameError`, since a reflection or shear would silently corrupt
    the frame-fused prediction.  An A within :data:`ORTHONORMAL_TOL` but further
    than :data:`SNAP_TOL` from orthonormal is replaced by the nearest rotation
    (its polar factor), so that ``A^-1 = A^T`` holds to rounding: the frame fusion
    maps precisions as ``A Lambda A^T`` and local states as ``A^T (x - b)``.  A and b are
    read-only.
    """

    __slots__ = ('A', 'b')

    def __init__(
        self, A: ArrayLike | None = None, b: ArrayLike | None = None, name: str = 'frame'
    ) -> None:
        A = np.eye(3) if A is None else np.array(A, dtype=float)
        b = np.zeros(3) if b is None else np.array(b, dtype=float).reshape(-1)
        if A.shape != (3, 3):
            raise FrameError(f'{name}: rotation A must be 3x3, got {A.shape}')
        if b.shape != (3,):
            raise FrameError(f'{name}: translation b must have 3 entries, got {b.shape}')
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise FrameError(f'{name}: pose is not finite')
        err = np.abs(A.T @ A - np.eye(3)).max()
        if err > ORTHONORMAL_TOL:
            raise FrameError(
                f'{name}: rotation A is not orthonormal (max |A^T A - I| = {err:.3g})'
            )
        det = np.linalg.det(A)
        if det < 0:
            raise FrameError(
                f'{name}: rotation A has det {det:.6g}; a reflection is not a rigid pose'
            )
        rotation: np.ndarray = A
        if err > SNAP_TOL:
            U, _, Vt = np.linalg.svd(A)
            rotation = U @ Vt  # det +1: A is within ORTHONORMAL_TOL of a rotation
        rotation.setflags(write=False)
        b.setflags(write=False)
        self.A, self.b = rotation, b

    @classmethod
    def identity(cls) -> RigidTransform:
        return cls()

    @classmethod
    def from_matrix(cls, T: ArrayLike, name: str = 'frame') -> RigidTransform:
        """From a 4x4 homogeneous matrix whose last row is (0, 0, 0, 1)."""
        T = np.asarray(T, dtype=float)
        if T.shape != (4, 4):
            raise FrameError(f'{name}: homogeneous matrix must be 4x4, got {T.shape}')
        if not np.allclose(T[3], [0, 0, 0, 1], atol=ORTHONORMAL_TOL):
            raise FrameError(
                f'{name}: last row of a homogeneous matrix must be (0, 0, 0, 1), got'
                f' {T[3].tolist()}'
            )
        return cls(T[:3, :3], T[:3, 3], name=name)

    @classmethod
    def from_pose(
        cls, position: ArrayLike, quaternion: ArrayLike, name: str = 'frame'
    ) -> RigidTransform:
        """From a position (m) and a unit quaternion (x, y, z, w)."""
        return cls(
            quat_to_matrix(as_unit_quaternion(quaternion, f'{name} orientation')),
            position,
            name=name,
        )

    @property
    def quaternion(self) -> np.ndarray:
        """Return the orientation as a unit quaternion in (x, y, z, w) order, w >= 0."""
        return matrix_to_quat(self.A)

    def matrix(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.A
        T[:3, 3] = self.b
        return T

    def inverse(self) -> RigidTransform:
        return RigidTransform(self.A.T, -self.A.T @ self.b)

    def __matmul__(self, other: RigidTransform) -> RigidTransform:
        """Composition: ``(self @ other)`` maps other's local frame through self."""
        return RigidTransform(self.A @ other.A, self.A @ other.b + self.b)

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, RigidTransform)
            and np.array_equal(self.A, other.A)
            and np.array_equal(self.b, other.b)
        )

    def __repr__(self) -> str:
        return f'RigidTransform(b={self.b.tolist()}, q_xyzw={self.quaternion.round(6).tolist()})'

    # -- points and covariances (positions, 3-D) --------------------------------
    def to_local(self, x: ArrayLike) -> np.ndarray:
        """World points (..., 3) -> frame coordinates ``A^T (x - b)``."""
        return (np.asarray(x, dtype=float) - self.b) @ self.A

    def to_world(self, x_local: ArrayLike) -> np.ndarray:
        """Frame points (..., 3) -> world ``A x + b``."""
        return np.asarray(x_local, dtype=float) @ self.A.T + self.b

    def cov_to_local(self, S: ArrayLike) -> np.ndarray:
        """World covariances (..., 3, 3) -> frame ``A^T S A``."""
        return self.A.T @ np.asarray(S, dtype=float) @ self.A

    def cov_to_world(self, S_local: ArrayLike) -> np.ndarray:
        """Frame covariances (..., 3, 3) -> world ``A S A^T``."""
        return self.A @ np.asarray(S_local, dtype=float) @ self.A.T

    # -- full state maps (position, or position + quaternion) --------------------
    def state_map(self, dim: int) -> tuple[np.ndarray, np.ndarray]:
        """
        Linear map (M, c) with ``state_world = M state_local + c``.

        dim 3: position only, ``M = A``.  dim 7: position and quaternion
        (x, y, z, w), ``M = blockdiag(A, L(q_A))`` since ``q_world = q_A * q_local``.
        M is orthogonal in both cases, so ``state_local = M^T (state_world - c)``.
        """
        if dim == 3:
            return self.A, self.b
        if dim == 7:
            M = np.zeros((7, 7))
            M[:3, :3] = self.A
            M[3:, 3:] = quat_left_matrix(self.quaternion)
            c = np.zeros(7)
            c[:3] = self.b
            return M, c
        raise FrameError(
            f'state dimension must be 3 (position) or 7 (position + quaternion), got {dim}'
        )


def unit_up(up: ArrayLike, name: str = 'paired frame') -> np.ndarray:
    """
    Return the up axis ``up`` as a unit 3-vector.

    Raises :class:`FrameError` unless it is 3 finite numbers whose norm is > 0 and finite: a
    tiny axis (1e-320) has a norm that underflows to 0, a huge one (1e308) one that overflows,
    and neither normalises.
    """
    up = np.asarray(up, dtype=float)
    with np.errstate(over='ignore'):  # an overflowing norm is refused like a zero one
        norm = np.linalg.norm(up) if up.shape == (3,) and np.all(np.isfinite(up)) else 0.0
    if not 0 < norm < math.inf:
        raise FrameError(f'{name}: up axis must be a non-zero 3-vector of finite norm, got '
                         f'{up.tolist()}')
    return up / norm


def paired_frame(
    origin: RigidTransform,
    target: RigidTransform,
    up: ArrayLike = (0.0, 0.0, 1.0),
    name: str = 'paired frame',
) -> RigidTransform:
    """
    Return the frame of an ordered object pair (TP-ProMP sec. II-E).

    Origin at `origin`'s centre, x towards `target`'s centre, y the unit vector orthogonal
    to x closest to `up`, z = x cross y.  Raises :class:`FrameError` when the objects coincide or x
    is parallel to up, or up is no axis (:func:`unit_up`).
    """
    u = unit_up(up, name)
    x = np.asarray(target.b - origin.b)
    dist = np.linalg.norm(x)
    if dist < 1e-6:
        raise FrameError(
            f'{name}: the two objects coincide (distance {dist:.3g} m); the pair has no direction'
        )
    x = x / dist
    y = u - (u @ x) * x
    if np.linalg.norm(y) < 1e-6:
        raise FrameError(
            f'{name}: the direction between the objects is parallel to the up axis {u.tolist()}'
        )
    y /= np.linalg.norm(y)
    return RigidTransform(np.column_stack([x, y, np.cross(x, y)]), origin.b, name=name)


def continuous_quaternions(q: ArrayLike) -> np.ndarray:
    """
    Flip quaternion signs so consecutive samples lie in one hemisphere.

    q and -q are the same rotation; interpolating or averaging neighbours on
    opposite hemispheres would take the long way round.

    Parameters
    ----------
    q : array, shape (T, 4)
        Quaternions (x, y, z, w) in time order.

    Returns
    -------
    array, shape (T, 4)
        The same rotations, each with q_t . q_(t-1) >= 0 (a zero product keeps the sign).

    """
    q = np.asarray(q, dtype=float)
    flips = np.sign(np.einsum('ti,ti->t', q[1:], q[:-1]))
    flips[flips == 0] = 1.0
    return q * np.concatenate([[1.0], np.cumprod(flips)])[:, None]
