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
Task-Parameterized ProMP (Yao, Chen & Tripp, RA-L 2024).

Learning: each demo's trajectory is expressed in every task frame r,
``x_r = M_r^T (x - c_r)`` (eq. 2; for positions M_r = A_r, c_r = b_r; for
position + quaternion states also q_r = q_A^-1 * q), the R local trajectories
are stacked into one (T, D*R) trajectory and one ProMP is fit over the stacked
weights -- or a Gaussian mixture of ProMPs for multi-modal demos (sec. II-E).

Prediction for new object poses (eq. 8-9): per frame the marginal
N(Phi mu_w, Phi Sigma_w Phi^T + Sigma_eps) is mapped to the world,
N(M_r mu_r + c_r, M_r Sigma_r M_r^T), and the frames are fused by the product
of Gaussians, Sigma = (sum_r Sigma_r^-1)^-1, mu = Sigma sum_r Sigma_r^-1 mu_r;
each mixture component gives one mode.

Via-points (eq. 10-11): a world-frame state at a phase is mapped into every
frame with the scene's poses and the stacked weights are conditioned on all of
them at once; a mixture's modes are re-weighted by how well each explains them.

A frame is an object's own pose or a paired-object frame 'o->o2' (origin at o,
x towards o2, y closest to up).  The frame set of a fit is 'objects' (each
object's own frame), 'selected' (per object, its own or a pair frame, where
the demos cluster tightest, sec. II-E) or 'all' (each object's own frame and
every ordered pair frame); predictions always take the objects' poses.

Arrays crossing this interface: positions in metres (world = the frame the
object poses are given in), quaternions (x, y, z, w), phases in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass
import functools
import itertools
import math
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence, TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .basis import Basis, CACHE_SIZE, keep, phase_key
from .demos import (
    check_frame_poses,
    check_phases,
    Demo,
    interp_columns,
    MAX_COORDINATE_M,
    ViaPoint,
)
from .errors import CovarianceError, DemoError, FrameError, TPProMPError
from .frames import as_unit_quaternion, continuous_quaternions, paired_frame, RigidTransform
from .mixture import fit_mixture
from .model_file import load_model, save_model, STATE_LAYOUTS, weight_dimension_problem
from .promp import inverse_sym3, ProMP

if TYPE_CHECKING:  # both build on this module
    from .auto import Score
    from .preprocess.pipeline import Pipeline

#: Phases at which the demos' spread is compared when frames are selected.
SELECTION_PHASES = 50
#: Frame sets of :meth:`TPProMP.fit` (see :func:`frame_set`).
FRAME_SETS = ('objects', 'selected', 'all')


@dataclass(frozen=True)
class Mode:
    """
    One mode of a prediction.

    Mixture weight, mean (T, D) and covariance (T, D, D), world frame.
    """

    weight: float
    mean: np.ndarray
    cov: np.ndarray


@dataclass(frozen=True)
class FrameSpec:
    """A task frame: the pose of object `origin`, or the paired frame origin -> target."""

    origin: str
    target: str | None = None

    @property
    def name(self) -> str:
        return self.origin if self.target is None else f'{self.origin}->{self.target}'

    def pose(self, object_poses: Mapping[str, RigidTransform], up: ArrayLike) -> RigidTransform:
        """Return this frame's RigidTransform, from a dict object name -> RigidTransform."""
        if self.target is None:
            return object_poses[self.origin]
        return paired_frame(
            object_poses[self.origin], object_poses[self.target], up, name=f'frame {self.name!r}'
        )


@functools.lru_cache(maxsize=16)
def _block_diagonal(n: int, D: int) -> np.ndarray:
    """Flat indices into an (n D, n D) matrix of its n diagonal D x D blocks' entries, in order."""
    i, a, b = np.indices((n, D, D)).reshape(3, -1)
    index = (i * D + a) * (n * D) + i * D + b
    index.setflags(write=False)
    return index


def check_demos(demos: Iterable[Demo]) -> tuple[list[Demo], tuple[str, ...]]:
    """Validate demos; return them as a list and the object names they share (in order)."""
    demos = list(demos)
    if len(demos) < 2:
        raise TPProMPError(f'need at least 2 demonstrations, got {len(demos)}')
    for i, d in enumerate(demos):
        if not isinstance(d, Demo):
            raise DemoError(f'#{i}', 'demo', f'expected a Demo, got {type(d).__name__}')
    first = demos[0]
    names = tuple(first.frames)
    if not names:
        raise FrameError(f'demo {first.name!r}: has no task frames')
    for d in demos[1:]:
        if set(d.frames) != set(names):
            raise FrameError(
                f"demo {d.name!r}: frames {sorted(d.frames)} differ from demo {first.name!r}'s "
                f'{sorted(names)}'
            )
        if d.dim != first.dim:
            raise DemoError(
                d.name,
                'states',
                f"dimension {d.dim} differs from demo {first.name!r}'s {first.dim}",
            )
    return demos, names


def checked_object_poses(
    object_poses: Mapping[str, RigidTransform], names: Sequence[str]
) -> tuple[list[RigidTransform], np.ndarray]:
    """
    :func:`check_frame_poses` of 'object poses': the poses of ``names`` and their local rows.

    The rows as :func:`stacked_local_rows`.  Valid scenes pass on the poses' reach alone;
    anything else goes through check_frame_poses itself, which raises its specific error (or
    accepts what it accepts).
    """
    if isinstance(object_poses, dict):
        got = [object_poses.get(n) for n in names]
        poses = [p for p in got if isinstance(p, RigidTransform)]
        if len(poses) == len(got) and max(p.reach for p in poses) <= MAX_COORDINATE_M:
            return poses, stacked_local_rows(poses)
    poses = check_frame_poses(object_poses, names, 'object poses')
    return poses, stacked_local_rows(poses)


def _symmetric(S: np.ndarray) -> np.ndarray:
    return 0.5 * (S + np.swapaxes(S, -1, -2))


def product_of_gaussians(means: ArrayLike, covs: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """
    Fuse R Gaussians per point (TP-ProMP eq. 8-9): means (..., R, D), covs (..., R, D, D).

    Sigma = (sum_r Sigma_r^-1)^-1 and mu = Sigma sum_r Sigma_r^-1 mu_r, computed in
    information form with batched SPD solves, never explicit inverses of the
    (possibly ill-conditioned) covariances.  Returns mean (..., D), cov (..., D, D).

    Parameters
    ----------
    means : array, shape (..., R, D)
        The R Gaussians' means.
    covs : array, shape (..., R, D, D)
        Their covariances.

    Returns
    -------
    mean : array, shape (..., D)
        The product's mean.
    cov : array, shape (..., D, D)
        The product's covariance.

    """
    means = np.asarray(means, dtype=float)
    covs = np.asarray(covs, dtype=float)
    D = means.shape[-1]
    eye = np.broadcast_to(np.eye(D), covs.shape)
    try:
        info = np.linalg.solve(covs, np.concatenate([eye, means[..., None]], axis=-1)).sum(axis=-3)
        fused = np.linalg.solve(
            _symmetric(info[..., :D]),
            np.concatenate([np.broadcast_to(np.eye(D), info[..., :D].shape), info[..., D:]], -1),
        )
    except np.linalg.LinAlgError:
        raise CovarianceError('product of Gaussians: a covariance is singular') from None
    return fused[..., D], _symmetric(fused[..., :D])


def select_frames(
    demos: Sequence[Demo], objects: Sequence[str], up: ArrayLike
) -> tuple[tuple[FrameSpec, ...], dict[str, float | str]]:
    """
    Per object, its own frame or a paired frame o->o2: the one where the demos cluster tightest.

    Score of a candidate = min over phases of the total position variance (m^2)
    across demos in that frame.  Returns (frames, scores); a candidate that is
    degenerate in some demo (objects coincide, direction parallel to up) is
    skipped and its score is the reason.
    """
    z = np.linspace(0.0, 1.0, SELECTION_PHASES)
    frames: list[FrameSpec] = []
    scores: dict[str, Any] = {}
    for o in objects:
        best: FrameSpec | None = None
        for target in [None] + [t for t in objects if t != o]:
            spec = FrameSpec(o, target)
            try:
                local = np.stack(
                    [
                        interp_columns(
                            z, d.phase, spec.pose(d.frames, up).to_local(d.states[:, :3])
                        )
                        for d in demos
                    ]
                )
            except FrameError as e:
                scores[spec.name] = str(e)
                continue
            scores[spec.name] = float(local.var(axis=0).sum(axis=1).min())
            if best is None or scores[spec.name] < scores[best.name]:
                best = spec
        if best is None:
            raise FrameError(
                f'object {o!r}: no usable frame among its own and paired frames: {scores}'
            )
        frames.append(best)
    return tuple(frames), scores


def all_frames(objects: Sequence[str]) -> tuple[FrameSpec, ...]:
    """Each object's own frame, then every ordered pair frame o->o2, in the objects' order."""
    return tuple(FrameSpec(o) for o in objects) + tuple(
        FrameSpec(o, t) for o in objects for t in objects if t != o
    )


def frame_set(
    demos: Sequence[Demo], objects: Sequence[str], which: str, up: ArrayLike
) -> tuple[tuple[FrameSpec, ...], dict[str, float | str] | None]:
    """
    Return the frames (FrameSpecs) of frame set ``which`` for these demos.

    And the selection scores (or None).

    'objects': each object's own frame; 'selected': :func:`select_frames`;
    'all': :func:`all_frames`, every pair frame checked for degeneracy in every demo.
    """
    if which == 'selected':
        return select_frames(demos, objects, up)
    if which == 'objects':
        return tuple(FrameSpec(o) for o in objects), None
    if which != 'all':
        raise TPProMPError(f'frames must be one of {list(FRAME_SETS)}, got {which!r}')
    frames = all_frames(objects)
    for d in demos:
        for f in frames[len(objects):]:
            try:
                f.pose(d.frames, up)
            except FrameError as e:
                raise FrameError(f'demo {d.name!r}: {e}') from None
    return frames, None


def frame_set_of(
    frames: Iterable[FrameSpec], objects: Sequence[str], selected: bool = False
) -> str:
    """
    Which frame set ``frames`` (FrameSpecs) over ``objects`` are.

    'all', 'objects', else 'selected'.

    selected: the frames came from a selection, so own frames only still count as 'selected'.
    """
    frames = tuple(frames)
    if len(objects) > 1 and frames == all_frames(objects):
        return 'all'
    if not selected and frames == tuple(FrameSpec(o) for o in objects):
        return 'objects'
    return 'selected'


def _canonical(q: np.ndarray) -> np.ndarray:
    """Q or -q, whichever has its largest-magnitude entry positive: a sign-free reference."""
    return q if q[np.argmax(np.abs(q))] >= 0 else -q


def _align_quaternions(stacked: Sequence[np.ndarray], D: int, R: int) -> list[np.ndarray]:
    """
    Bring each frame's local quaternions (x, y, z, w) of every demo into one hemisphere.

    stacked: list of (T_n, R*D) local trajectories whose quaternions are already
    sign-continuous in time.  Per frame, a demo is negated when its mean
    quaternion points away from the (canonically signed) first demo's.
    """
    out = [s.copy() for s in stacked]
    for r in range(R):
        q = slice(r * D + 3, r * D + 7)
        ref = _canonical(out[0][:, q].mean(axis=0))
        for s in out:
            if s[:, q].mean(axis=0) @ ref < 0:
                s[:, q] *= -1.0
    return out


def stack_local(states: np.ndarray, poses: Sequence[RigidTransform]) -> np.ndarray:
    """
    World states (T, D) -> stacked frame-local states (T, D*R), x_r = M_r^T (x - c_r) (eq. 2).

    For 7-D states the quaternions are first made sign-continuous in time.

    Parameters
    ----------
    states : array, shape (T, D)
        World states: position (m), then quaternion (x, y, z, w) when D is 7.
    poses : sequence of RigidTransform
        The R frames' poses in the world.

    Returns
    -------
    local : array, shape (T, D * R)
        The states in each frame, side by side.

    """
    D = states.shape[1]
    if D == 7:
        states = np.concatenate([states[:, :3], continuous_quaternions(states[:, 3:])], axis=1)
    parts = []
    for pose in poses:
        M, c = pose.state_map(D)
        parts.append((states - c) @ M)
    return np.concatenate(parts, axis=1)


def frame_trajectories(
    demos: Sequence[Demo],
    frames: Iterable[FrameSpec | str],
    up: ArrayLike = (0.0, 0.0, 1.0),
) -> list[tuple[np.ndarray, np.ndarray]]:
    """
    Every demo expressed in every frame and stacked: [(phases (T_n,), (T_n, D*R)), ...].

    frames: FrameSpecs (or object names).  For 7-D demos each frame's local
    quaternions are brought into one hemisphere across demos.
    """
    specs = [f if isinstance(f, FrameSpec) else FrameSpec(f) for f in frames]
    stacked = [stack_local(d.states, [f.pose(d.frames, up) for f in specs]) for d in demos]
    if demos[0].dim == 7:
        stacked = _align_quaternions(stacked, 7, len(specs))
    return [(d.phase, s) for d, s in zip(demos, stacked)]


def fuse_frames(
    means: np.ndarray, covs: np.ndarray, dim: int
) -> tuple[np.ndarray, np.ndarray]:
    """
    World-frame per-frame Gaussians (T, R, D), (T, R, D, D) -> fused mean (T, D), cov (T, D, D).

    The product of Gaussians; for 7-D states the frames' quaternion means are
    first brought to the hemisphere of the tightest frame at each phase, and
    the fused quaternion is normalised and made sign-continuous over phases.

    Parameters
    ----------
    means : array, shape (T, R, D)
        Each frame's mean in the world.
    covs : array, shape (T, R, D, D)
        Each frame's covariance in the world.
    dim : int
        D, 3 (position, m) or 7 (position, quaternion x, y, z, w).

    Returns
    -------
    mean : array, shape (T, D)
        The fused mean.
    cov : array, shape (T, D, D)
        The fused covariance.

    """
    if dim == 7:
        q = means[..., 3:]
        ref = np.argmin(
            np.trace(covs[..., 3:, 3:], axis1=-2, axis2=-1), axis=1
        )  # tightest frame per phase
        q_ref = q[np.arange(len(q)), ref]
        means = means.copy()
        means[..., 3:] *= np.where(np.einsum('trd,td->tr', q, q_ref) < 0, -1.0, 1.0)[..., None]
    mean, cov = product_of_gaussians(means, covs)
    if dim == 7:
        mean[:, 3:] = continuous_quaternions(
            mean[:, 3:] / np.linalg.norm(mean[:, 3:], axis=1, keepdims=True)
        )
    return mean, cov


#: Symmetric 3x3 matrices are packed as their entries (0,0) (0,1) (0,2) (1,1) (1,2) (2,2).
_PAIRS: tuple[Any, ...] = np.triu_indices(3)

#: The 1 and 0 that :func:`fusion_matrix`'s entries need besides the frames' numbers.
_UNIT_ROWS = np.zeros((4, 3))
_UNIT_ROWS[0, 0] = 1.0
_UNIT_ROWS.setflags(write=False)


def stacked_local_rows(frames: Sequence[RigidTransform]) -> np.ndarray:
    """Return x (R + 1, 4, 3) for :func:`fusion_matrix`: each frame's local_rows, then 1, 0, ..."""
    return np.array([f.local_rows for f in frames] + [_UNIT_ROWS])


@functools.lru_cache(maxsize=16)
def _fusion_index(R: int) -> np.ndarray:
    """
    Factor indices (2, 9, R * 12) of :func:`fusion_matrix`'s entries, flat into x.

    x from :func:`stacked_local_rows`: per frame r the 12 numbers (A_r row-major, A_r^T b_r),
    then 1 and 0 (and ten zeros).  Every entry of the fusion matrix is the product of two of
    them: rows 0-2 (world information vector A eta + A Lambda A^T b): A[i, l] * 1 on eta_l,
    A[i, k] (A^T b)[l] on Lambda_kl; rows 3-8 (packed world precision (i, j), i <= j): 0 on eta,
    A[i, k] A[j, l] on Lambda_kl.
    """
    one, zero = 12 * R, 12 * R + 1
    rows = [(i, 3) for i in range(3)] + list(zip(*_PAIRS))
    index = np.full((2, 9, R, 12), zero)
    for r in range(R):
        for w, (i, j) in enumerate(rows):  # j = 3: the row A^T b of the frame's 4 x 3 in x
            for k, l in itertools.product(range(3), repeat=2):  # noqa: E741, the paper's indices
                index[:, w, r, 3 + 3 * k + l] = 12 * r + 3 * i + k, 12 * r + 3 * j + l
            if j == 3:
                index[0, w, r, :3], index[1, w, r, :3] = 12 * r + 3 * i + np.arange(3), one
    flat = index.reshape(2, 9, 12 * R)
    flat.setflags(write=False)
    return flat


#: Observed entries of a position via-point.
_OBSERVED3 = np.ones(3, bool)
_OBSERVED3.setflags(write=False)
#: The mixture weights of one component.
_ONE = np.ones(1)
_ONE.setflags(write=False)


def local_information(mean: np.ndarray, precision: np.ndarray) -> np.ndarray:
    """
    Per-frame local marginals, means (3, R, T) and precisions (9, R, T), phases last.

    In information form for :func:`fuse_information`: (R * 12, T), per frame the rows
    Lambda mu (3) and the 9 entries of Lambda = cov^-1; phases last, so that every step
    works on whole rows.
    """
    R, T = mean.shape[1:]
    info = np.empty((R, 12, T))
    rows = info.transpose(1, 0, 2)  # (12, R, T) view
    rows[3:] = precision
    np.einsum('ijrt,jrt->irt', precision.reshape(3, 3, R, T), mean, out=rows[:3])
    return info.reshape(R * 12, T)


def fusion_matrix(x: np.ndarray) -> np.ndarray:
    """
    Return the map (9, R * 12) of the frames' local information to their summed world information.

    x: the frames' :func:`stacked_local_rows`.  Frame r's world precision is A Lambda A^T (A is
    a rotation, so this is the inverse of its world covariance A Lambda^-1 A^T) and its
    information vector A (eta + Lambda A^T b); rows: information vector (3), packed precision
    (6).  Each entry is a product of two numbers of x (:func:`_fusion_index`).
    """
    factors = x.take(_fusion_index(len(x) - 1))  # flat indices into x
    return np.multiply(factors[0], factors[1], out=factors[0])


def fuse_information(info: np.ndarray, fusion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the product of the frames' Gaussians in the world (eq. 8-9) for 3-D positions.

    Mean (T, 3), cov (T, 3, 3).  info (R * 12, T) from :func:`local_information`, fusion from
    :func:`fusion_matrix`: one matrix product sums the frames, one closed form inverts the sum.
    """
    fused = fusion @ info  # (9, T): information vector, packed precision
    cov = inverse_sym3(fused[3:], full=True).T.reshape(-1, 3, 3)
    return (cov @ fused[:3].T[:, :, None])[:, :, 0], cov


class _Scene:
    """
    A conditioned model's scene.

    The object poses (model order), the frames' M, c and local rows, and the fusion matrix once
    asked for.
    """

    __slots__ = ('poses', 'M', 'c', 'local_rows', 'fusion')

    def __init__(
        self,
        poses: tuple[RigidTransform, ...],
        M: np.ndarray,
        c: np.ndarray,
        local_rows: np.ndarray,
    ) -> None:
        for a in (M, c, local_rows):
            a.setflags(write=False)
        self.poses, self.M, self.c, self.local_rows = poses, M, c, local_rows
        self.fusion: np.ndarray | None = None

    def holds(self, object_poses: Mapping[str, RigidTransform], names: Sequence[str]) -> bool:
        """Tell whether object_poses (a dict) has this scene's pose objects (immutable)."""
        return isinstance(object_poses, dict) and all(
            object_poses.get(n) is p for n, p in zip(names, self.poses)
        )


class TPProMP:
    """
    A (mixture of) ProMP(s) over trajectories stacked across task frames.

    Use :meth:`fit` (or :meth:`fit_global` for the single-identity-frame
    baseline), then :meth:`predict` / :meth:`predict_modes` and :meth:`condition`.
    Instances are immutable; conditioning returns a new model.
    """

    def __init__(
        self,
        components: Iterable[ProMP],
        weights: ArrayLike,
        frames: Iterable[FrameSpec | tuple[str, ...]],
        objects: Iterable[str],
        dim: int,
        duration: float,
        up: Iterable[float] = (0.0, 0.0, 1.0),
        summary: Mapping[str, Any] | None = None,
        frame_set: str | None = None,
    ) -> None:
        self.components = tuple(components)
        self.mixture_weights = np.asarray(weights, dtype=float).reshape(-1)
        self.frames = tuple(f if isinstance(f, FrameSpec) else FrameSpec(*f) for f in frames)
        self.object_names = tuple(objects)
        self.dim = int(dim)
        self.duration = float(duration)
        self.up = tuple(float(u) for u in up)
        self.summary = dict(summary or {})
        # (component, phases' bytes) -> local information (see _fused); per instance, so a
        # conditioned or other model never sees it.  (_derived builds models without __init__.)
        self._information: dict[tuple[int, bytes], np.ndarray] = {}
        self._scene: _Scene | None = None  # a conditioned model's (see _maps)
        self._check_components()
        # the frame set: given (model files), else the fit's (kept through conditioning), else
        # read off the frames
        self.frame_set = (
            frame_set
            or self.summary.get('frame_set')
            or frame_set_of(self.frames, self.object_names, 'frame_scores_m2' in self.summary)
        )
        self._check_frames()
        self._own_frames = self.frames == tuple(FrameSpec(o) for o in self.object_names)

    def _check_components(self) -> None:
        """Raise TPProMPError unless dim, mixture weights and component ProMPs fit together."""
        if self.dim not in STATE_LAYOUTS:
            raise TPProMPError(f'state dimension must be 3 or 7, got {self.dim}')
        self._check_weights()
        for c in self.components:
            if c.n_dims != self.dim * len(self.frames) or c.basis != self.components[0].basis:
                raise TPProMPError(
                    f'component ProMP has {c.n_dims} dims, expected {self.dim} x '
                    f'{len(self.frames)} frames on one basis'
                )

    def _check_weights(self) -> None:
        """Raise TPProMPError unless there is one mixture weight per component, summing to 1."""
        # np.isclose(sum, 1) with its default tolerances, without its per-call cost
        if len(self.mixture_weights) != len(self.components) or not (
            abs(self.mixture_weights.sum() - 1.0) <= 1e-8 + 1e-5
        ):
            raise TPProMPError(
                f'{len(self.components)} components need as many mixture weights summing to 1, '
                f'got {self.mixture_weights.tolist()}'
            )

    def _check_frames(self) -> None:
        """Raise FrameError unless the frames refer to known objects and make the frame set."""
        missing = {n for f in self.frames for n in (f.origin, f.target) if n is not None} - set(
            self.object_names
        )
        if missing:
            raise FrameError(
                f'frames refer to unknown objects {sorted(missing)}; objects are'
                f' {self.object_names}'
            )
        fits = {
            'objects': self.frames == tuple(FrameSpec(o) for o in self.object_names),
            'selected': [f.origin for f in self.frames] == list(self.object_names),
            'all': self.frames == all_frames(self.object_names),
        }
        if not fits.get(self.frame_set, False):
            raise FrameError(
                f'frames {list(self.frame_names)} are not frame set {self.frame_set!r} of objects '
                f'{list(self.object_names)}'
            )

    @property
    def basis(self) -> Basis:
        return self.components[0].basis

    @property
    def promp(self) -> ProMP:
        """Return the most probable component's ProMP."""
        return self.components[int(np.argmax(self.mixture_weights))]

    @property
    def frame_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.frames)

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    @property
    def n_components(self) -> int:
        return len(self.components)

    @property
    def train_labels(self) -> np.ndarray:
        """Component index of each training demo (argmax responsibility), in training order."""
        return np.asarray(self.summary.get('train_labels', []), dtype=int)

    # -- learning -------------------------------------------------------------------
    @classmethod
    def fit(
        cls,
        demos: Sequence[Demo],
        basis: Basis | None = None,
        learner: str = 'em',
        n_components: int | None = 1,
        component_range: tuple[int, int] = (1, 4),
        paired_frames: bool = False,
        up: Sequence[float] = (0.0, 0.0, 1.0),
        seed: int = 0,
        frames: str | None = None,
        **options: Any,
    ) -> TPProMP:
        """
        Learn from demos (each with a pose for every object).

        n_components: mixture size; None chooses it over component_range by held-out likelihood.
        frames: the frame set, one of :data:`FRAME_SETS` (see :func:`frame_set`);
        default 'objects', or 'selected' with ``paired_frames=True`` (its older
        name).  Other options go to :meth:`ProMP.fit` (or :func:`fit_mixture`).
        A weight dimension over :data:`.model_file.MAX_WEIGHTS` is refused before fitting.
        """
        demos, objects = check_demos(demos)
        basis = basis or Basis()
        if frames is None:
            frames = 'selected' if paired_frames else 'objects'
        elif paired_frames and frames != 'selected':
            raise TPProMPError(
                f"paired_frames=True is frames='selected', but frames={frames!r} was given"
            )
        which = frames
        specs, scores = frame_set(demos, objects, which, up)
        # before fitting: a model too large to load and predict with is never made
        problem = weight_dimension_problem(
            demos[0].dim, len(specs), basis.n_features, n_components or max(component_range)
        )
        if problem:
            raise TPProMPError(f'model too large: {problem}')
        trajectories = frame_trajectories(demos, specs, up)
        summary = {
            'demos': [d.name for d in demos],
            'durations_s': [d.duration for d in demos],
            'frame_set': which,
        }
        if scores is not None:
            summary['frame_scores_m2'] = scores
        weights: list[float] | np.ndarray
        if n_components == 1:
            promp = ProMP.fit(trajectories, basis, learner=learner, **options)
            components, weights = [promp], [1.0]
            summary.update(promp.summary, train_labels=[0] * len(demos))
        else:
            if learner != 'em':
                raise TPProMPError(
                    f"a mixture is learned by EM: learner must be 'em', got {learner!r}"
                )
            mix = fit_mixture(
                trajectories, basis, n_components, component_range, seed=seed, **options
            )
            components, weights = mix.components, mix.weights
            summary.update(mix.summary, train_labels=mix.labels.tolist())
        duration = float(np.mean([d.duration for d in demos]))
        return cls(components, weights, specs, objects, demos[0].dim, duration, up, summary)

    @classmethod
    def fit_auto(
        cls,
        demos: Iterable[Demo],
        frame_sets: Sequence[str] = FRAME_SETS,
        n_rbfs: Sequence[int] | None = None,
        pipelines: Mapping[str, Pipeline | None] | None = None,
        progress: Callable[[int, int, Score], Any] | None = None,
        **options: Any,
    ) -> TPProMP:
        """
        Choose frame set x n_rbf (x preprocessing) by leave-one-demo-out error on ``demos``.

        Fit the best on all.

        demos: as recorded (at least 3); they are also the held-out truth.
        n_rbfs: basis sizes (default :data:`.auto.N_RBFS`); pipelines: label ->
        preprocessing Pipeline or None (as given), default the demos as given
        only (:func:`.auto.preprocessing_variants` gives crop / DTW on and off).
        The returned model's summary['auto'] holds every candidate's held-out
        errors (m), the choice and the time; see :mod:`.auto`.  Other options
        go to :func:`.auto.fit_auto` and :meth:`fit`.
        """
        from .auto import N_RBFS, fit_auto  # auto builds on this module

        return fit_auto(
            cls,
            demos,
            frame_sets,
            N_RBFS if n_rbfs is None else n_rbfs,
            pipelines,
            progress=progress,
            **options,
        )[0]

    @classmethod
    def fit_global(
        cls, demos: Sequence[Demo], basis: Basis | None = None, learner: str = 'em', **options: Any
    ) -> TPProMP:
        """Plain ProMP baseline: one identity frame named 'world', object poses ignored."""
        world = {'world': RigidTransform()}
        demos = [
            Demo(d.times, d.states, world, d.name) if isinstance(d, Demo) else d for d in demos
        ]
        return cls.fit(demos, basis, learner, **options)

    # -- prediction -------------------------------------------------------------------
    def frame_poses(self, object_poses: Mapping[str, RigidTransform]) -> list[RigidTransform]:
        """Return the model's frames' poses for a dict object name -> RigidTransform (world)."""
        checked_object_poses(object_poses, self.object_names)
        return [f.pose(object_poses, self.up) for f in self.frames]

    def _maps(
        self, object_poses: Mapping[str, RigidTransform]
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the frames' state maps M (R, D, D) and offsets c (R, D) in a checked scene.

        A conditioned model keeps those of the scene it was conditioned in, for the same pose
        objects (RigidTransforms are immutable).
        """
        if self._scene is not None and self._scene.holds(object_poses, self.object_names):
            return self._scene.M, self._scene.c
        return self._scene_maps(object_poses)[1:3]

    def _fusion(self, object_poses: Mapping[str, RigidTransform]) -> np.ndarray:
        """Return :func:`fusion_matrix` of a checked scene (3-D); a conditioned model keeps its."""
        scene = self._scene
        if scene is not None and scene.holds(object_poses, self.object_names):
            if scene.fusion is None:
                scene.fusion = fusion_matrix(scene.local_rows)
            return scene.fusion
        if self._own_frames:  # the frames are the objects' poses
            return fusion_matrix(checked_object_poses(object_poses, self.object_names)[1])
        return fusion_matrix(self._scene_maps(object_poses)[3])

    def _scene_maps(
        self, object_poses: Mapping[str, RigidTransform]
    ) -> tuple[tuple[RigidTransform, ...], np.ndarray, np.ndarray, np.ndarray]:
        """Return the checked scene's object poses (model order), M, c (see _maps), local rows."""
        poses, rows = checked_object_poses(object_poses, self.object_names)
        if self.dim == 3 and self._own_frames:  # the frames are the objects' poses
            M = rows[:-1, :3]
            return tuple(poses), M, np.array([p.b for p in poses]), rows
        frames = [f.pose(object_poses, self.up) for f in self.frames]
        maps = [f.state_map(self.dim) for f in frames]
        return (
            tuple(poses),
            np.array([m for m, _ in maps]),
            np.array([c for _, c in maps]),
            stacked_local_rows(frames),
        )

    def predict_frames(
        self,
        object_poses: Mapping[str, RigidTransform],
        phases: ArrayLike,
        component: int | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        Each frame's marginal in the world: means (T, R, D), covariances (T, R, D, D).

        component: index of the mixture component (default: the most probable).
        Quaternion means are normalised.
        """
        promp = self.promp if component is None else self.components[component]
        M, c = self._maps(object_poses)
        T, R, D = len(np.atleast_1d(phases)), self.n_frames, self.dim
        mean, cov = promp.marginal(phases, block=D)  # (T, R*D), (T, R, D, D)
        mean = np.einsum('rde,tre->trd', M, mean.reshape(T, R, D)) + c
        cov = M @ cov @ np.swapaxes(M, -1, -2)
        if D == 7:
            mean[..., 3:] /= np.linalg.norm(mean[..., 3:], axis=-1, keepdims=True)
        return mean, cov

    def _fused(
        self,
        object_poses: Mapping[str, RigidTransform],
        phases: ArrayLike,
        component: int,
        fusion: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """
        World mean (T, D) and covariance (T, D, D) of one component, its frames fused.

        For 3-D positions the frames' local marginals depend only on the component and the
        phases, so their information form is kept per phases and each scene costs one
        product and one closed-form inverse (:func:`fuse_information`); ``fusion``, the
        scene's :meth:`_fusion` if the caller has it already (it is the same for every
        component).
        """
        if self.dim != 3:
            return fuse_frames(*self.predict_frames(object_poses, phases, component), self.dim)
        cache = self._information
        key = phase_key(phases)
        info = None if key is None else cache.get((component, key))
        if info is None:  # phases not seen before: check them
            z = self.basis.checked_phases(phases)
            info = cache.get((component, z.tobytes()))
            if info is None:
                promp = self.components[component]
                mean = promp._pair_marginal(z, 3)[0].reshape(-1, 3, len(z)).transpose(1, 0, 2)
                info = local_information(mean, promp._block_precision(z))
                info.setflags(write=False)
                keep(cache, (component, z.tobytes()), info, CACHE_SIZE * self.n_components)
        return fuse_information(info, self._fusion(object_poses) if fusion is None else fusion)

    def predict_modes(
        self, object_poses: Mapping[str, RigidTransform], phases: ArrayLike
    ) -> list[Mode]:
        """
        Every mode: list of :class:`Mode` (weight, mean (T, D), cov (T, D, D)).

        Most probable first.
        """
        order = np.argsort(-self.mixture_weights, kind='stable')
        fusion = self._fusion(object_poses) if self.dim == 3 and len(order) > 1 else None
        return [
            Mode(
                float(self.mixture_weights[c]), *self._fused(object_poses, phases, int(c), fusion)
            )
            for c in order
        ]

    def predict(
        self, object_poses: Mapping[str, RigidTransform], phases: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray]:
        """World-frame mean (T, D) and covariance (T, D, D) of the most probable mode."""
        best = 0 if len(self.components) == 1 else int(np.argmax(self.mixture_weights))
        return self._fused(object_poses, phases, best)

    # -- via-points -------------------------------------------------------------------
    def condition(
        self, object_poses: Mapping[str, RigidTransform], via_points: Sequence[ViaPoint]
    ) -> TPProMP:
        """
        Return a new model conditioned on world-frame via-points for this scene (eq. 10-11).

        Each via-point is mapped into every frame with the scene's poses; the
        returned model's predictions are meant for the same object poses.  With
        a mixture, every component is conditioned and the mixture weights
        become pi_c N(via-points | component c) / sum, the posterior
        responsibility of each mode for the via-points.
        """
        via_points = list(via_points)
        if not via_points:
            raise TPProMPError('condition: no via-points given')
        scene = _Scene(*self._scene_maps(object_poses))
        M, c = scene.M, scene.c
        R, D, V = self.n_frames, self.dim, len(via_points)
        state, cov, mask = (
            np.array(a) for a in zip(*(self._via_state(vp, i) for i, vp in enumerate(via_points)))
        )
        phases = np.array([vp.phase for vp in via_points], dtype=float)  # each checked
        # in every frame r: M_r^T (x - c_r), with covariance M_r^T cov M_r, independent over
        # frames and via-points (block diagonal)
        values = ((state[:, None, None, :] - c[:, None, :]) @ M).reshape(V, R * D)
        n = V * R * D
        obs_cov: np.ndarray = np.zeros((n, n))
        isotropic = all(vp.cov is None and vp.orientation_cov is None for vp in via_points)
        if isotropic:
            # std I per block stays std I under the orthogonal, block-diagonal M_r: exactly the
            # same noise in every frame and scene, so the conditioning's gain is kept across them
            local_cov = np.repeat(cov, R, axis=0)  # (V R, D, D), frames inner
        else:
            local_cov = np.swapaxes(M, -1, -2) @ cov[:, None] @ M  # (V, R, D, D)
        obs_cov.reshape(-1)[_block_diagonal(V * R, D)] = local_cov.reshape(-1)
        observed = None  # all
        if D == 7 and not mask.all():  # orientations left free
            observed = np.tile(mask, (1, R))
            obs_cov = obs_cov[observed.reshape(-1)][:, observed.reshape(-1)]
        components, log_post = [], []
        for promp, weight in zip(self.components, self.mixture_weights):
            vals = self._hemisphere_like(promp, phases, values) if D == 7 else values
            cond, log_evidence = promp._kalman(
                phases,
                observed,
                vals.reshape(-1) if observed is None else vals[observed],
                obs_cov,
                keep_gain=isotropic,
            )
            components.append(cond)
            log_post.append(math.log(max(weight, 1e-300)) + log_evidence)
        if len(log_post) == 1 and math.isfinite(log_post[0]):
            weights = _ONE  # the posterior responsibility of a single mode
        else:
            log_weights = np.array(log_post)
            weights = np.exp(log_weights - log_weights.max())
            weights /= weights.sum()
        summary = {
            **self.summary,
            'conditioned_on': len(via_points) + self.summary.get('conditioned_on', 0),
        }
        out = self._derived(components, weights, summary)
        out._scene = scene  # its predictions are meant for this scene
        return out

    def _derived(
        self, components: Sequence[ProMP], weights: np.ndarray, summary: dict[str, Any]
    ) -> TPProMP:
        """
        Return this model with other components and mixture weights (e.g. conditioned ones).

        Frames, objects, dimension, duration and up are this checked model's and the components
        come from its own, so only the weights are checked again; the caches start empty.
        """
        out = object.__new__(TPProMP)
        out.components, out.mixture_weights, out.summary = tuple(components), weights, summary
        out.frames, out.object_names, out.dim = self.frames, self.object_names, self.dim
        out.duration, out.up, out.frame_set = self.duration, self.up, self.frame_set
        out._own_frames, out._information, out._scene = self._own_frames, {}, None
        if weights is not _ONE:
            out._check_weights()
        return out

    def _hemisphere_like(
        self, promp: ProMP, phases: np.ndarray, values: np.ndarray
    ) -> np.ndarray:
        """
        Via-point quaternions, per frame.

        Negated where they point away from the ProMP's mean there.
        """
        mean = promp.marginal(phases)[0]
        values = values.copy()
        for r in range(self.n_frames):
            q = slice(r * self.dim + 3, r * self.dim + 7)
            values[:, q] *= np.where(
                np.einsum('vd,vd->v', values[:, q], mean[:, q]) < 0, -1.0, 1.0
            )[:, None]
        return values

    def _via_state(self, vp: ViaPoint, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World state (D,), covariance (D, D) and observed mask (D,) of via-point i."""
        what = f'via-point {i}'
        if not (isinstance(vp.phase, (int, float)) and 0.0 <= vp.phase <= 1.0):
            check_phases([vp.phase], f'{what} phase')  # anything but a plain number in [0, 1]
        D = self.dim
        position = self._vector(vp.position, 3, f'{what} position')
        position_cov = self._covariance(vp.cov, vp.std, 3, f'{what} position')
        if D == 3 and vp.orientation is None:
            return position, position_cov, _OBSERVED3
        state, cov, mask = np.zeros(D), np.eye(D), np.zeros(D, bool)
        state[:3], cov[:3, :3], mask[:3] = position, position_cov, True
        if vp.orientation is not None:
            if D != 7:
                raise TPProMPError(
                    f'{what}: has an orientation but the model is position-only ({D}-D)'
                )
            q = self._vector(vp.orientation, 4, f'{what} orientation')
            state[3:] = as_unit_quaternion(q, f'{what} orientation')
            cov[3:, 3:] = self._covariance(
                vp.orientation_cov, vp.orientation_std, 4, f'{what} orientation'
            )
            mask[3:] = True
        return state, cov, mask

    @staticmethod
    def _vector(v: ArrayLike, n: int, what: str) -> np.ndarray:
        v = np.asarray(v, dtype=float).reshape(-1)
        if v.shape != (n,) or not np.isfinite(v).all():
            raise TPProMPError(
                f'{what}: expected {n} finite numbers, got {np.asarray(v).tolist()}'
            )
        return v

    @staticmethod
    def _covariance(cov: ArrayLike | None, std: float | None, n: int, what: str) -> np.ndarray:
        if (cov is None) == (std is None):
            raise CovarianceError(f'{what}: give exactly one of a covariance or a scalar std')
        if std is not None:
            std = float(std)
            if not (math.isfinite(std) and std > 0):
                raise CovarianceError(f'{what}: std must be a positive number, got {std}')
            return std**2 * np.eye(n)
        cov = np.asarray(cov, dtype=float)
        if cov.shape != (n, n) or not np.all(np.isfinite(cov)):
            raise CovarianceError(
                f'{what}: covariance must be a finite {n}x{n} matrix, got shape {cov.shape}'
            )
        # np.allclose(cov, cov.T, rtol=1e-9, atol=1e-15) for finite entries, at a third of its cost
        if not (np.abs(cov - cov.T) <= 1e-15 + 1e-9 * np.abs(cov.T)).all():
            raise CovarianceError(f'{what}: covariance is not symmetric')
        if np.linalg.eigvalsh(cov).min() <= 0:
            raise CovarianceError(f'{what}: covariance is singular or not positive definite')
        return cov

    # -- model files ------------------------------------------------------------------
    def save(self, path: str | Path) -> str:
        """Write the model to one .npz file atomically; see :mod:`.model_file` for the format."""
        return save_model(self, path)

    @classmethod
    def load(cls, path: str | Path) -> TPProMP:
        """
        Read a model file (format version 1 to 3).

        Anything unreadable or inconsistent raises :class:`ModelFileError` and nothing is
        half-loaded.
        """
        return load_model(path, cls)
