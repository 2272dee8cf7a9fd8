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
Object poses from tracked parts (TP-ProMP eq. 1).

By the SVD method of Arun, Huang & Blostein (1987).

An object is seen as N tracked parts (markers, keypoints).  The template is
an observation where all N parts are visible (by default the medoid of those,
see :func:`choose_template`); its frame has the parts'
centre as origin and the world's axes (A1 = I, b1 = centre).  In each demo
the rigid transform (A2, b2) that maps the template parts, in the template
frame, onto the N' <= N visible parts is fitted by least squares, and the
object pose is (A1 A2, A1 b2 + b1).  The pose of the template observation
itself is therefore (I, centre); every other pose is relative to it, which is
all TP-ProMP needs (the same fixed offset in every demo).  Where the
orientation does not matter the paper keeps only the position (A = I):
``Pipeline(position_only=...)``.

Units: part positions in metres in the world frame; an occluded part is a row of NaN.
"""

from dataclasses import dataclass
from typing import Iterable

import numpy as np
from numpy.typing import ArrayLike

from ..errors import DemoError, FrameError, TPProMPError
from ..frames import RigidTransform

#: Least visible parts that fix a rigid pose.
MIN_PARTS = 3
#: Default least RMS distance (m) of the visible parts from their best-fit line.
MIN_SPREAD = 1e-3
#: Part layouts whose summed distances to the others differ by at most this (m) per other
#: layout tie: far below any tracker's noise, so rounding never decides between equal layouts.
TIE = 1e-9


def spread_off_line(points: np.ndarray) -> float:
    """
    RMS distance (m) of points (N, 3) from their best-fit line.

    0 for collinear or coincident points.
    """
    centred = np.asarray(points, dtype=float) - np.mean(points, axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    return float(np.sqrt((s[1:] ** 2).sum() / len(centred)))


def _geometry_problem(points: np.ndarray, min_spread: float) -> str | None:
    """Why the points cannot fix a rigid pose, or None."""
    if len(points) < MIN_PARTS:
        return f'{len(points)} points, need at least {MIN_PARTS}'
    spread = spread_off_line(points)
    if spread <= min_spread:
        return (
            f'the points are collinear: RMS distance from their best-fit line {spread * 1e3:.3g}'
            f' mm <= {min_spread * 1e3:.3g} mm, so the rotation about that line is undetermined'
        )
    return None


def arun_fit(source: ArrayLike, target: ArrayLike, min_spread: float = 0.0) -> RigidTransform:
    """
    Least-squares rigid transform with ``target_i ~ A source_i + b``, reflection-safe.

    source, target: (N, 3) corresponding points (m), N >= 3, the source not
    collinear (spread off its best-fit line > ``min_spread`` m).  With the
    centred points P, Q and H = P^T Q = U S V^T, A = V diag(1, 1, det(V U^T)) U^T
    (the det factor turns a reflection into the nearest rotation), b = q_mean - A p_mean.
    """
    source = np.asarray(source, dtype=float)
    target = np.asarray(target, dtype=float)
    if source.ndim != 2 or source.shape[1] != 3 or source.shape != target.shape:
        raise TPProMPError(
            f'arun_fit: need two (N, 3) arrays of corresponding points, got {source.shape} '
            f'and {target.shape}'
        )
    if not (np.all(np.isfinite(source)) and np.all(np.isfinite(target))):
        raise TPProMPError('arun_fit: points are not finite')
    problem = _geometry_problem(source, min_spread)
    if problem:
        raise TPProMPError(f'arun_fit: {problem}')
    return _svd_fit(source, target)


def _svd_fit(source: np.ndarray, target: np.ndarray) -> RigidTransform:
    """:func:`arun_fit` on (N, 3) finite points, unchecked: one optimum even if collinear."""
    p_mean, q_mean = source.mean(axis=0), target.mean(axis=0)
    U, _, Vt = np.linalg.svd((source - p_mean).T @ (target - q_mean))
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    A = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return RigidTransform(A, q_mean - A @ p_mean)


def layout_distance(a: ArrayLike, b: ArrayLike) -> float:
    """
    RMS distance (m) between two layouts of the same parts after the best rigid alignment.

    a, b: (N, 3) finite part positions (m), in the same part order.  Moving the object gives 0;
    a mislabelled or displaced part gives about its error over sqrt(N).  Defined for collinear
    parts too (the residual does not depend on the undetermined rotation about the line).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    residual = b - _svd_fit(a, b).to_world(a)
    return float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))


@dataclass(frozen=True)
class ObjectTemplate:
    """
    All N parts of an object seen at once.

    Parts (N, 3) world positions (m), and where they came from.
    """

    parts: np.ndarray
    source: str = 'template'

    def __post_init__(self) -> None:
        parts = np.array(self.parts, dtype=float)
        if parts.ndim != 2 or parts.shape[1] != 3 or not np.all(np.isfinite(parts)):
            raise FrameError(
                f'template from {self.source!r}: parts must be a finite (N, 3) array, '
                f'got shape {parts.shape}'
            )
        parts.setflags(write=False)
        object.__setattr__(self, 'parts', parts)

    @property
    def centre(self) -> np.ndarray:
        """b1, the template frame's origin: the mean of the parts (m)."""
        return self.parts.mean(axis=0)

    def pose(
        self,
        observed: ArrayLike,
        demo: str = 'demo',
        frame: str = 'object',
        min_spread: float = MIN_SPREAD,
    ) -> RigidTransform:
        """
        Return the object pose in the world (eq. 1) from one observation of its parts.

        observed: (N, 3) part positions (m) in the template's part order, an
        occluded part as a row containing NaN.  Needs at least 3 visible parts
        whose template positions are not collinear (spread > ``min_spread`` m).
        Problems raise DemoError naming the demo and the field ``objects[frame]``.
        """
        field = f'objects[{frame!r}]'
        observed = np.asarray(observed, dtype=float)
        n = len(self.parts)
        if observed.shape != (n, 3):
            raise DemoError(
                demo,
                field,
                f'expected ({n}, 3) tracked parts like the template from '
                f'{self.source!r}, got shape {observed.shape}',
            )
        visible = np.all(np.isfinite(observed), axis=1)
        if visible.sum() < MIN_PARTS:
            raise DemoError(
                demo,
                field,
                f'only {visible.sum()} of {n} tracked parts visible, need at least {MIN_PARTS}',
            )
        centre = self.centre
        local = self.parts[visible] - centre  # template frame: A1 = I, b1 = centre
        problem = _geometry_problem(local, min_spread)
        if problem:
            raise DemoError(
                demo, field, f'visible parts {np.flatnonzero(visible).tolist()}: {problem}'
            )
        relative = arun_fit(local, observed[visible] - centre)  # (A2, b2) in the template frame
        return RigidTransform(
            relative.A, relative.b + centre, name=f'{demo} {frame}'
        )  # (A1 A2, A1 b2 + b1)


def _medoid(layouts: list[np.ndarray]) -> int:
    """
    Index of the medoid of part layouts (N, 3) given in name order; ties go to the first.

    Of the layouts with the part count most of them share (one with another count could not serve
    most recordings), the one with the least summed :func:`layout_distance` to those others.
    """
    n = len(layouts)
    mismatched, cost = np.zeros(n, dtype=int), np.zeros(n)
    for i in range(n):
        for j in range(i + 1, n):  # each pair once, in name order: equal sums in any input order
            if layouts[i].shape != layouts[j].shape:
                mismatched[[i, j]] += 1
                continue
            d = layout_distance(layouts[i], layouts[j])
            cost[i] += d
            cost[j] += d
    fewest = mismatched == mismatched.min()
    tied = fewest & (cost <= cost[fewest].min() + TIE * n)
    return int(np.argmax(tied))


def choose_template(
    observations: Iterable[tuple[str, ArrayLike]], frame: str = 'object'
) -> ObjectTemplate:
    """
    Return the :class:`ObjectTemplate` of the medoid observation with every part visible.

    observations: (demo name, parts (N, 3) m) pairs in any order, occluded parts as NaN rows.
    Of the observations that see every part, the template is the one whose layout lies closest
    to the others': the least summed :func:`layout_distance` (RMS after rigid alignment) to them;
    sums within ``TIE`` m per observation tie, and the first name goes.  The template fixes
    every fitted object frame, hence the model, so it depends on the observations' content, not
    their order (bag names).  A real observation rather than a mean of the aligned layouts: its
    frame stays one the object was seen in (pose (I, centre) there) and the report can name it,
    and unlike the first one seen, the medoid is not a view with swapped or misplaced parts
    while most views are good.  FrameError when no observation sees every part.
    """
    full = sorted(
        (
            ObjectTemplate(parts, name)
            for name, parts in ((n, np.asarray(p, dtype=float)) for n, p in observations)
            if parts.ndim == 2 and np.all(np.isfinite(parts))
        ),
        key=lambda template: template.source,  # name order: the input order cannot matter
    )
    if not full:
        raise FrameError(
            f'object {frame!r}: no demo sees all of its tracked parts at once; '
            'give a template (all parts visible)'
        )
    return full[_medoid([template.parts for template in full])]
