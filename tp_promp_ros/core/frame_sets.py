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
Task frames, frame sets (TP-ProMP sec. II-E) and the demos stacked across frames (eq. 2).

A frame is an object's own pose or a paired-object frame 'o->o2' (origin at o,
x towards o2, y closest to up).  The frame set of a fit is 'objects' (each
object's own frame), 'selected' (per object, its own or a pair frame, where
the demos cluster tightest) or 'all' (each object's own frame and every
ordered pair frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .demos import Demo, interp_columns
from .errors import FrameError, TPProMPError
from .frames import continuous_quaternions, paired_frame, RigidTransform

#: Phases at which the demos' spread is compared when frames are selected.
SELECTION_PHASES = 50
#: Frame sets of :meth:`.TPProMP.fit` (see :func:`frame_set`).
FRAME_SETS = ('objects', 'selected', 'all')
#: The up axis a fit takes by default (paired frames' y axis is the closest to it).
UP = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class FrameSpec:
    """A task frame: the pose of object `origin`, or the paired frame origin -> target."""

    origin: str
    target: str | None = None

    @property
    def name(self) -> str:
        return self.origin if self.target is None else f'{self.origin}->{self.target}'

    def pose(self, object_poses: Mapping[str, RigidTransform], up: ArrayLike) -> RigidTransform:
        """
        Return this frame's RigidTransform, from a dict object name -> RigidTransform.

        Of a :class:`ScenePoses`, a paired frame is made once and kept there.
        """
        if self.target is None:
            return object_poses[self.origin]
        if not isinstance(object_poses, ScenePoses):
            return paired_frame(object_poses[self.origin], object_poses[self.target], up,
                                name=f'frame {self.name!r}')
        key = (self, tuple(float(u) for u in np.ravel(up)))
        if key not in object_poses.paired:
            object_poses.paired[key] = self.pose(dict(object_poses), up)
        return object_poses.paired[key]


class ScenePoses(dict):
    """
    One scene's object poses (a dict name -> RigidTransform) that keep their paired frames.

    :meth:`FrameSpec.pose` makes each paired frame of it once (a FrameError is raised again
    each time), bit for bit what it makes of a plain dict: a validation predicts each
    held-out demo's scene with every candidate's fold fit (:func:`.auto.validate`).  Not to be
    changed once a frame is made of it.
    """

    def __init__(self, poses: Mapping[str, RigidTransform]) -> None:
        super().__init__(poses)
        self.paired: dict[tuple[FrameSpec, tuple[float, ...]], RigidTransform] = {}


class FrameCache:
    """
    Frame poses, frame-local trajectories and frame selections of demos, each computed once.

    :meth:`.TPProMP.fit` makes a fresh one per fit; the fits of one validation
    (:func:`.auto.validate`: every fold x basis size of a frame set, on the same demo objects)
    share one, so a demo's paired frames and its trajectory in the frames are computed once,
    not once per fit, and a training set's selected frames once, not once per basis size.
    Keyed by the demo object(s) (held, so that their ids stay their own), the frame(s) and the
    up axis; the values are those the uncached computation gives, bit for bit (a FrameError is
    raised again each time it is asked for).
    """

    def __init__(self) -> None:
        self._values: dict[tuple[Any, ...], Any] = {}
        self._demos: dict[int, Demo] = {}

    def _value(self, key: tuple[Any, ...], demos: Sequence[Demo], make: Callable[[], Any]) -> Any:
        """Return make()'s value for (key, demos), made at the first call."""
        k = tuple(id(d) for d in demos) + key
        if k not in self._values:
            self._demos.update((id(d), d) for d in demos)
            try:
                self._values[k] = make()
            except FrameError as e:
                self._values[k] = e
        value = self._values[k]
        if isinstance(value, FrameError):
            raise FrameError(str(value))
        return value

    def pose(self, demo: Demo, spec: FrameSpec, up: ArrayLike) -> RigidTransform:
        """Return the pose of frame ``spec`` in demo's scene, as :meth:`FrameSpec.pose` does."""
        up = tuple(float(u) for u in np.ravel(up))
        return self._value(('pose', spec, up), (demo,), lambda: spec.pose(demo.frames, up))

    def selection_positions(self, demo: Demo, spec: FrameSpec, up: ArrayLike) -> np.ndarray:
        """
        Return demo's positions in frame ``spec`` at :data:`SELECTION_PHASES` phases.

        Returns
        -------
        local : array, shape (SELECTION_PHASES, 3)
            The positions in the frame, interpolated at phases evenly spaced on [0, 1].

        """
        up = tuple(float(u) for u in np.ravel(up))
        return self._value(
            ('selection', spec, up),
            (demo,),
            lambda: interp_columns(
                np.linspace(0.0, 1.0, SELECTION_PHASES),
                demo.phase,
                self.pose(demo, spec, up).to_local(demo.states[:, :3]),
            ),
        )

    def stacked(self, demo: Demo, specs: Sequence[FrameSpec], up: ArrayLike) -> np.ndarray:
        """
        Return :func:`stack_local` of demo in the frames ``specs``.

        Returns
        -------
        local : array, shape (T, D * R)
            The demo's states in each of the R frames, side by side.

        """
        up = tuple(float(u) for u in np.ravel(up))
        return self._value(
            ('stacked', tuple(specs), up),
            (demo,),
            lambda: stack_local(demo.states, [self.pose(demo, f, up) for f in specs]),
        )

    def selected(
        self, demos: Sequence[Demo], objects: Sequence[str], up: ArrayLike
    ) -> tuple[tuple[FrameSpec, ...], dict[str, float | str]]:
        """Return :func:`select_frames` of these demos (the scores a copy of their own)."""
        up = tuple(float(u) for u in np.ravel(up))
        frames, scores = self._value(
            ('selected', tuple(objects), up),
            demos,
            lambda: select_frames(demos, objects, up, self),
        )
        return frames, dict(scores)


def select_frames(
    demos: Sequence[Demo],
    objects: Sequence[str],
    up: ArrayLike,
    cache: FrameCache | None = None,
) -> tuple[tuple[FrameSpec, ...], dict[str, float | str]]:
    """
    Per object, its own frame or a paired frame o->o2: the one where the demos cluster tightest.

    Score of a candidate = min over phases of the total position variance (m^2)
    across demos in that frame.  Returns (frames, scores); a candidate that is
    degenerate in some demo (objects coincide, direction parallel to up) is
    skipped and its score is the reason.  cache: a :class:`FrameCache` shared
    with other fits (default a fresh one).
    """
    cache = FrameCache() if cache is None else cache
    frames: list[FrameSpec] = []
    scores: dict[str, Any] = {}
    for o in objects:
        best: FrameSpec | None = None
        for target in [None] + [t for t in objects if t != o]:
            spec = FrameSpec(o, target)
            try:
                local = np.stack([cache.selection_positions(d, spec, up) for d in demos])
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
    demos: Sequence[Demo],
    objects: Sequence[str],
    which: str,
    up: ArrayLike,
    cache: FrameCache | None = None,
) -> tuple[tuple[FrameSpec, ...], dict[str, float | str] | None]:
    """
    Return the frames (FrameSpecs) of frame set ``which`` for these demos.

    And the selection scores (or None).

    'objects': each object's own frame; 'selected': :func:`select_frames`;
    'all': :func:`all_frames`, every pair frame checked for degeneracy in every demo.
    cache: a :class:`FrameCache` shared with other fits (default a fresh one).
    """
    cache = FrameCache() if cache is None else cache
    if which == 'selected':
        return cache.selected(demos, objects, up)
    if which == 'objects':
        return tuple(FrameSpec(o) for o in objects), None
    if which != 'all':
        raise TPProMPError(f'frames must be one of {list(FRAME_SETS)}, got {which!r}')
    frames = all_frames(objects)
    for d in demos:
        for f in frames[len(objects):]:
            try:
                cache.pose(d, f, up)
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
    up: ArrayLike = UP,
    cache: FrameCache | None = None,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """
    Every demo expressed in every frame and stacked: [(phases (T_n,), (T_n, D*R)), ...].

    frames: FrameSpecs (or object names).  For 7-D demos each frame's local
    quaternions are brought into one hemisphere across demos.  cache: a
    :class:`FrameCache` shared with other fits (default a fresh one).
    """
    cache = FrameCache() if cache is None else cache
    specs = [f if isinstance(f, FrameSpec) else FrameSpec(f) for f in frames]
    stacked = [cache.stacked(d, specs, up) for d in demos]
    if demos[0].dim == 7:
        stacked = _align_quaternions(stacked, 7, len(specs))
    return [(d.phase, s) for d, s in zip(demos, stacked)]
