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
from functools import cached_property
import math
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .basis import Basis
from .demos import (check_demos, check_frame_poses, check_phases, Demo, is_integer,
                    via_point_state, ViaPoint)
from .errors import FrameError, PhaseError, TPProMPError
from .frame_sets import (
    all_frames,
    frame_set,
    frame_set_of,
    frame_trajectories,
    FrameCache,
    FrameSpec,
    UP,
)
from .frames import RigidTransform
from .fusion import fuse_frames, fuse_positions, inverse_spd, to_world
from .limits import weight_dimension_problem
from .mixture import fit_mixture
from .observe import observe as observe_motion
from .promp import marginals_at, ProMP, ViaPointUpdate


@dataclass(frozen=True)
class Mode:
    """
    One mode of a prediction.

    Mixture weight, mean (T, D) and covariance (T, D, D), world frame.
    """

    weight: float
    mean: np.ndarray
    cov: np.ndarray


def via_point_list(via_points: Sequence[ViaPoint]) -> list[ViaPoint]:
    """Return the via-points as a list, or raise TPProMPError unless they are ViaPoint s."""
    if isinstance(via_points, ViaPoint):
        raise TPProMPError('condition: via_points must be a sequence of ViaPoint, got one '
                           'ViaPoint; give [via_point]')
    out = list(via_points)
    if not out:
        raise TPProMPError('condition: no via-points given')
    for i, vp in enumerate(out):
        if not isinstance(vp, ViaPoint):
            raise TPProMPError(f'condition: via-point {i} is a {type(vp).__name__}, expected a '
                               'ViaPoint')
    return out


class PredictionPlan:
    """
    A model's prediction at fixed phases, for any scene (:meth:`TPProMP.at_phases`).

    What depends on the phases alone is computed once: each component's frame-local marginals
    N(Phi mu_w, Phi Sigma_w Phi^T + Sigma_eps) and, for 3-D states, their information form (on
    first use: a 7-D plan fuses its frames in covariance form, :func:`.fusion.gain_product`).
    A scene then costs
    the map to the world and the product of Gaussians; via-points cost their conditioning, not
    the marginals again.  A node predicting at the same phases as the objects move keeps one
    plan per model.

    Attributes
    ----------
    model : TPProMP
        The model it predicts (for a conditioned plan, the model before conditioning).
    phases : array, shape (T,)
        The phases, checked.
    basis : array, shape (T, K)
        psi at the phases.
    weights : array, shape (C,)
        The mixture weights (conditioned ones for a conditioned plan).
    means : array, shape (C, T, R, D)
        Each component's local means, per phase and frame.
    covs : array, shape (C, T, R, D, D)
        Their local covariances, observation noise included.
    precisions : array, shape (C, T, R, D, D)
        The covariances' inverses, computed on first use.
    information : array, shape (C, T, R, D)
        precisions @ means, computed on first use.
    conditioned : bool
        Whether it is the plan of the model conditioned on via-points (:meth:`condition`).

    """

    def __init__(
        self,
        model: TPProMP,
        phases: np.ndarray,
        basis: np.ndarray,
        weights: np.ndarray,
        means: np.ndarray,
        covs: np.ndarray,
        conditioned: bool = False,
    ) -> None:
        self.model, self.phases, self.basis, self.weights = model, phases, basis, weights
        self.means, self.covs, self.conditioned = means, covs, conditioned

    # the information form is the 3-D fusion's (fuse_positions); a 7-D plan fuses by gains
    @cached_property
    def precisions(self) -> np.ndarray:
        """Return the local covariances' inverses (C, T, R, D, D)."""
        return inverse_spd(self.covs, 'frame marginal')

    @cached_property
    def information(self) -> np.ndarray:
        """Return precisions @ means (C, T, R, D)."""
        return np.einsum('...de,...e->...d', self.precisions, self.means)

    def condition(
        self, object_poses: Mapping[str, RigidTransform], via_points: Sequence[ViaPoint]
    ) -> PredictionPlan:
        """
        Return the plan at these phases of the model conditioned on via-points (eq. 10-11).

        As ``model.condition(object_poses, via_points).at_phases(phases)``.

        Conditioning (:meth:`TPProMP.condition`) leaves Sigma_w' = Sigma_w - Y^T Y, so the
        local marginals become Phi Sigma_w' Phi^T = Phi Sigma_w Phi^T - (Y Phi^T)^T (Y Phi^T)
        per frame block: no (p, p) covariance is formed.  Meant for the same object poses.  A
        conditioned plan has no weight covariance to condition again: give all via-points at
        once (or condition the model).
        """
        if self.conditioned:
            raise TPProMPError('plan.condition: this plan is conditioned already; give all '
                               'via-points to one condition')
        return self.updated(*self.model.via_point_updates(object_poses, via_points))

    def updated(
        self, updates: Sequence[ViaPointUpdate] | None, weights: np.ndarray
    ) -> PredictionPlan:
        """
        Return the plan at these phases of the model with these updates and mixture weights.

        As ``model.replaced([c.updated(u) for ...], weights).at_phases(phases)``: each
        component's :class:`.ViaPointUpdate` (None: the weights alone), its local marginals
        Phi Sigma_w Phi^T - (Y Phi^T)^T (Y Phi^T) (:meth:`condition`).
        """
        if updates is None:
            return PredictionPlan(self.model, self.phases, self.basis, weights, self.means,
                                  self.covs, self.conditioned)
        T, R, D = self.means.shape[1:]
        M, K = R * D, self.basis.shape[1]
        means, covs = [], []
        for update, cov in zip(updates, self.covs):
            means.append((self.basis @ update.mean.reshape(M, K).T).reshape(T, R, D))
            projected = (update.rows.reshape(-1, M, K) @ self.basis.T).reshape(-1, R, D, T)
            covs.append(cov - np.einsum('nrdt,nret->trde', projected, projected))
        return PredictionPlan(
            self.model, self.phases, self.basis, weights, np.array(means), np.array(covs), True
        )

    def predict_frames(
        self, object_poses: Mapping[str, RigidTransform], component: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each frame's marginal in the world: see :meth:`TPProMP.predict_frames`."""
        c = int(np.argmax(self.weights)) if component is None else component
        if not (isinstance(c, (int, np.integer)) and 0 <= c < len(self.weights)):
            raise TPProMPError(f'component must be an index 0 .. {len(self.weights) - 1} of the '
                               f'mixture, got {component!r}')
        return self._world(*self.model.state_maps(object_poses), c)

    def _world(
        self, maps: np.ndarray, offsets: np.ndarray, c: int, at: slice | np.ndarray = slice(None)
    ) -> tuple[np.ndarray, np.ndarray]:
        """Component c's frame marginals in the world at phases ``at``, (T, R, D), (T, R, D, D)."""
        means, covs = to_world(maps, offsets, self.means[c, at], self.covs[c, at])
        if self.model.dim == 7:
            means[..., 3:] /= np.linalg.norm(means[..., 3:], axis=-1, keepdims=True)
        return means, covs

    def _fused(
        self, maps: np.ndarray, offsets: np.ndarray, c: int, at: slice | np.ndarray = slice(None)
    ) -> tuple[np.ndarray, np.ndarray]:
        """World mean (T, D) and cov (T, D, D) of component c at phases ``at``, frames fused."""
        if self.model.dim == 3:
            return fuse_positions(maps, offsets, self.information[c, at], self.precisions[c, at])
        # the R - 1 solves of the covariance form, not R + 1 inverses: an observed motion
        # builds a plan per update (eq. O2)
        return fuse_frames(*self._world(maps, offsets, c, at), self.model.dim, by_gain=True)

    def predict_modes(
        self, object_poses: Mapping[str, RigidTransform], others: np.ndarray | None = None
    ) -> list[Mode]:
        """
        Every mode in this scene, most probable first: see :meth:`TPProMP.predict_modes`.

        ``others``: the indices of the phases at which the modes after the first are predicted
        (default all), for a caller that reads no more of them: the rest is not fused.
        """
        maps, offsets = self.model.state_maps(object_poses)
        order = np.argsort(-self.weights, kind='stable')
        at = [slice(None)] + [slice(None) if others is None else others] * (len(order) - 1)
        return [Mode(float(self.weights[c]), *self._fused(maps, offsets, int(c), phases))
                for c, phases in zip(order, at)]

    def predict(
        self, object_poses: Mapping[str, RigidTransform]
    ) -> tuple[np.ndarray, np.ndarray]:
        """World mean (T, D) and covariance (T, D, D) of the most probable mode in this scene."""
        maps, offsets = self.model.state_maps(object_poses)
        return self._fused(maps, offsets, int(np.argmax(self.weights)))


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
        self._check_components()
        # the frame set: given (model files), else the fit's (kept through conditioning), else
        # read off the frames
        self.frame_set = (
            frame_set
            or self.summary.get('frame_set')
            or frame_set_of(self.frames, self.object_names, 'frame_scores_m2' in self.summary)
        )
        self._check_frames()

    def _check_components(self) -> None:
        """Raise TPProMPError unless dim, mixture weights and component ProMPs fit together."""
        if self.dim not in (3, 7):  # positions, or positions and quaternions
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
        if len(self.mixture_weights) != len(self.components) or not np.isclose(
            self.mixture_weights.sum(), 1.0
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
        return self.components[self.best_component]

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
        up: Sequence[float] = UP,
        seed: int = 0,
        frames: str | None = None,
        frame_cache: FrameCache | None = None,
        **options: Any,
    ) -> TPProMP:
        """
        Learn from demos (each with a pose for every object).

        n_components: mixture size; None chooses it over component_range by held-out likelihood.
        frames: the frame set, one of :data:`.frame_sets.FRAME_SETS` (see
        :func:`.frame_sets.frame_set`); default 'objects', or 'selected' with
        ``paired_frames=True`` (its older name).  frame_cache: a :class:`.FrameCache`
        shared by many fits on the same demo objects (e.g. a validation's), so that their
        frame poses and frame-local trajectories are computed once; default a fresh one.
        Other options go to :meth:`ProMP.fit`
        (or :func:`fit_mixture`).  A weight dimension over :data:`.limits.MAX_WEIGHTS` is
        refused before fitting.
        """
        demos, objects = check_demos(demos)
        basis = basis or Basis()
        if not isinstance(basis, Basis):
            raise TPProMPError(f'basis must be a Basis (e.g. Basis(n_rbf=10)), got {basis!r}')
        if n_components is not None and not (is_integer(n_components) and n_components >= 1):
            raise TPProMPError(f'n_components must be an int >= 1 (or None: chosen), got '
                               f'{n_components!r}')
        if frames is None:
            frames = 'selected' if paired_frames else 'objects'
        elif paired_frames and frames != 'selected':
            raise TPProMPError(
                f"paired_frames=True is frames='selected', but frames={frames!r} was given"
            )
        which = frames
        frame_cache = FrameCache() if frame_cache is None else frame_cache
        specs, scores = frame_set(demos, objects, which, up, frame_cache)
        # before fitting: a model too large to load and predict with is never made
        problem = weight_dimension_problem(
            demos[0].dim, len(specs), basis.n_features, n_components or max(component_range)
        )
        if problem:
            raise TPProMPError(f'model too large: {problem}')
        trajectories = frame_trajectories(demos, specs, up, frame_cache)
        summary = {
            'demos': [d.name for d in demos],
            'durations_s': [d.as_recorded_duration for d in demos],  # not aligned ones
            # the demos' sampling: observe keeps an observed stream no denser
            'sample_period_s': float(np.median(np.concatenate([np.diff(d.times) for d in demos]))),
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
    def fit_global(
        cls, demos: Sequence[Demo], basis: Basis | None = None, learner: str = 'em', **options: Any
    ) -> TPProMP:
        """Plain ProMP baseline: one identity frame named 'world', object poses ignored."""
        world = {'world': RigidTransform()}
        demos = [
            Demo(d.times, d.states, world, d.name) if isinstance(d, Demo) else d for d in demos
        ]
        return cls.fit(demos, basis, learner, **options)

    @property
    def best_component(self) -> int:
        """Index of the most probable component (the first of equals)."""
        return int(np.argmax(self.mixture_weights))

    # -- prediction -------------------------------------------------------------------
    def frame_poses(self, object_poses: Mapping[str, RigidTransform]) -> list[RigidTransform]:
        """Return the model's frames' poses for a dict object name -> RigidTransform (world)."""
        check_frame_poses(object_poses, self.object_names, 'object poses')
        return [f.pose(object_poses, self.up) for f in self.frames]

    def state_maps(
        self, object_poses: Mapping[str, RigidTransform]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return the frames' state maps M (R, D, D) and offsets c (R, D) in this scene."""
        maps = [f.state_map(self.dim) for f in self.frame_poses(object_poses)]
        return np.array([M for M, _ in maps]), np.array([c for _, c in maps])

    def at_phases(self, phases: ArrayLike) -> PredictionPlan:
        """Return the :class:`PredictionPlan` of this model at these phases (T,), T >= 1."""
        z = check_phases(phases)
        if not len(z):
            raise PhaseError('phases: none given; a prediction needs one phase at least')
        psi = self.basis(z)
        T, R, D = len(z), self.n_frames, self.dim
        means, covs = marginals_at(self.components, psi, block=D)
        return PredictionPlan(self, z, psi, self.mixture_weights,
                              means.reshape(-1, T, R, D), covs)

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
        return self.at_phases(phases).predict_frames(object_poses, component)

    def predict_modes(
        self, object_poses: Mapping[str, RigidTransform], phases: ArrayLike
    ) -> list[Mode]:
        """
        Every mode: list of :class:`Mode` (weight, mean (T, D), cov (T, D, D)).

        Most probable first.
        """
        return self.at_phases(phases).predict_modes(object_poses)

    def predict(
        self, object_poses: Mapping[str, RigidTransform], phases: ArrayLike
    ) -> tuple[np.ndarray, np.ndarray]:
        """World-frame mean (T, D) and covariance (T, D, D) of the most probable mode."""
        return self.at_phases(phases).predict(object_poses)

    # -- via-points -------------------------------------------------------------------
    def condition(
        self, object_poses: Mapping[str, RigidTransform], via_points: Sequence[ViaPoint]
    ) -> TPProMP:
        """
        Return a new model conditioned on world-frame via-points for this scene (eq. 10-11).

        Each via-point is mapped into every frame with the scene's poses and the stacked
        weights are conditioned on all of them at once (:meth:`.ProMP.condition`); the
        returned model's predictions are meant for the same object poses.  With a mixture,
        every component is conditioned and the mixture weights become
        pi_c N(via-points | component c) / sum, the posterior responsibility of each mode for
        the via-points.

        Parameters
        ----------
        object_poses : dict of str to RigidTransform
            The scene: every object's pose in the world.
        via_points : sequence of ViaPoint
            World-frame via-points (position, optionally orientation for 7-D models).

        Returns
        -------
        TPProMP
            The conditioned model; this one is unchanged.

        """
        via_points = via_point_list(via_points)
        updates, weights = self.via_point_updates(object_poses, via_points)
        components = [c.updated(u) for c, u in zip(self.components, updates)]
        summary = {
            **self.summary,
            'conditioned_on': len(via_points) + self.summary.get('conditioned_on', 0),
        }
        return self.replaced(components, weights, summary=summary)

    def replaced(
        self, components: Iterable[ProMP] | None = None, weights: ArrayLike | None = None,
        duration: float | None = None, summary: Mapping[str, Any] | None = None,
    ) -> TPProMP:
        """Return a copy with these components, weights, duration or summary (None: its own)."""
        return type(self)(
            self.components if components is None else components,
            self.mixture_weights if weights is None else weights, self.frames, self.object_names,
            self.dim, self.duration if duration is None else duration, self.up,
            self.summary if summary is None else summary, self.frame_set)

    #: Follow a motion from its observed start: phase, speed, mode and the conditioned model
    #: (:func:`.observe.observe`, eq. O1-O4, with this model as ``model``).
    observe = observe_motion

    def via_point_updates(
        self, object_poses: Mapping[str, RigidTransform], via_points: Sequence[ViaPoint]
    ) -> tuple[list[ViaPointUpdate], np.ndarray]:
        """
        Return each component's :meth:`.ProMP.via_point_update` and the conditioned weights.

        Arguments as :meth:`condition`.
        """
        via_points = via_point_list(via_points)
        states, covs, masks = (
            np.array(a)
            for a in zip(
                *(via_point_state(vp, self.dim, f'via-point {i}')
                  for i, vp in enumerate(via_points))
            )
        )
        phases = np.array([vp.phase for vp in via_points], dtype=float)  # each checked
        return self.state_updates(object_poses, phases, states, covs,
                                  None if masks.all() else masks)

    def state_updates(
        self, object_poses: Mapping[str, RigidTransform], phases: np.ndarray,
        states: np.ndarray, covs: np.ndarray, masks: np.ndarray | None = None,
    ) -> tuple[list[ViaPointUpdate], np.ndarray]:
        """
        Return :meth:`via_point_updates` of world states given as arrays, already checked.

        Parameters
        ----------
        object_poses : dict of str to RigidTransform
            The scene.
        phases : array, shape (V,)
            The states' phases, in [0, 1].
        states : array, shape (V, D)
            World states (positions, and unit quaternions for a 7-D model).
        covs : array, shape (V, D, D)
            Their covariances, independent between states.
        masks : array of bool, shape (V, D), optional
            The entries each state constrains; default all.

        Returns
        -------
        list of ViaPointUpdate, array of shape (C,)
            As :meth:`via_point_updates`: for many states (an observed motion, eq. O2) without
            a :class:`.ViaPoint` and its checks each.

        """
        maps, offsets = self.state_maps(object_poses)
        R, D, V = self.n_frames, self.dim, len(phases)
        # in every frame r: x_r = M_r^T (x - c_r) with covariance M_r^T Sigma M_r (eq. 2),
        # independent between frames
        values = ((states[:, None, None, :] - offsets[:, None, :]) @ maps).reshape(V, R * D)
        local_covs = np.zeros((V, R, D, R, D))
        for r, M in enumerate(maps):
            local_covs[:, r, :, r, :] = M.T @ covs @ M
        observed = None if masks is None else np.tile(masks, (1, R))
        updates, log_post = [], []
        for promp, weight in zip(self.components, self.mixture_weights):
            update = promp.via_point_update(
                phases,
                self._hemisphere_like(promp, phases, values) if D == 7 else values,
                local_covs.reshape(V, R * D, R * D),
                observed,
            )
            updates.append(update)
            log_post.append(math.log(max(weight, 1e-300)) + update.log_evidence)
        weights = np.exp(np.array(log_post) - max(log_post))
        return updates, weights / weights.sum()

    def _hemisphere_like(
        self, promp: ProMP, phases: np.ndarray, values: np.ndarray
    ) -> np.ndarray:
        """
        Via-point quaternions, per frame.

        Negated where they point away from the ProMP's mean there.
        """
        mean = promp.basis(phases) @ promp.mean.reshape(promp.n_dims, -1).T  # Phi mu_w
        values = values.copy()
        for r in range(self.n_frames):
            q = slice(r * self.dim + 3, r * self.dim + 7)
            values[:, q] *= np.where(
                np.einsum('vd,vd->v', values[:, q], mean[:, q]) < 0, -1.0, 1.0
            )[:, None]
        return values
