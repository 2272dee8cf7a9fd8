"""Task-Parameterized ProMP (Yao, Chen & Tripp, RA-L 2024).

Learning: each demo's trajectory is expressed in every task frame r,
``x_r = M_r^T (x - c_r)`` (eq. 2; for positions M_r = A_r, c_r = b_r), the R
local trajectories are stacked into one (T, D*R) trajectory and a single ProMP
is fit over the stacked weights.

Prediction for new frame poses (eq. 8-9): per frame the marginal
N(Phi mu_w, Phi Sigma_w Phi^T + Sigma_eps) is mapped to the world,
N(M_r mu_r + c_r, M_r Sigma_r M_r^T), and the frames are fused by the product
of Gaussians, Sigma = (sum_r Sigma_r^-1)^-1, mu = Sigma sum_r Sigma_r^-1 mu_r.

Via-points (eq. 10-11): a world-frame state at a phase is mapped into every
frame with the scene's poses and the stacked weights are conditioned on all of
them at once.

Arrays crossing this interface: positions in metres (world = the frame the
object poses are given in), quaternions (x, y, z, w), phases in [0, 1].
"""

import json
import os
import tempfile
import zipfile

import numpy as np

from .basis import Basis
from .demos import Demo, check_frame_poses, check_phases
from .errors import CovarianceError, DemoError, FrameError, ModelFileError, TPProMPError
from .frames import RigidTransform
from .promp import ProMP

MODEL_FORMAT = 'tp_promp_ros.model'
MODEL_VERSION = 1
STATE_LAYOUTS = {3: 'position x y z [m]', 7: 'position x y z [m] + quaternion x y z w'}


def _check_demos(demos):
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
            raise FrameError(f'demo {d.name!r}: frames {sorted(d.frames)} differ from demo {first.name!r}\'s '
                             f'{sorted(names)}')
        if d.dim != first.dim:
            raise DemoError(d.name, 'states', f'dimension {d.dim} differs from demo {first.name!r}\'s {first.dim}')
    return demos, names


def _symmetric(S):
    return 0.5 * (S + np.swapaxes(S, -1, -2))


def product_of_gaussians(means, covs):
    """Fuse R Gaussians per point (TP-ProMP eq. 8-9): means (..., R, D), covs (..., R, D, D).

    Sigma = (sum_r Sigma_r^-1)^-1 and mu = Sigma sum_r Sigma_r^-1 mu_r, computed in
    information form with batched SPD solves, never explicit inverses of the
    (possibly ill-conditioned) covariances.  Returns mean (..., D), cov (..., D, D).
    """
    means = np.asarray(means, dtype=float)
    covs = np.asarray(covs, dtype=float)
    D = means.shape[-1]
    eye = np.broadcast_to(np.eye(D), covs.shape)
    try:
        info = np.linalg.solve(covs, np.concatenate([eye, means[..., None]], axis=-1)).sum(axis=-3)
        fused = np.linalg.solve(_symmetric(info[..., :D]),
                                np.concatenate([np.broadcast_to(np.eye(D), info[..., :D].shape), info[..., D:]], -1))
    except np.linalg.LinAlgError:
        raise CovarianceError('product of Gaussians: a covariance is singular') from None
    return fused[..., D], _symmetric(fused[..., :D])


class TPProMP:
    """A ProMP over trajectories stacked across task frames.

    Use :meth:`fit` (or :meth:`fit_global` for the single-identity-frame
    baseline), then :meth:`predict` and :meth:`condition`.  Instances are
    immutable; conditioning returns a new model.
    """

    def __init__(self, promp, frame_names, dim, duration, summary=None):
        frame_names = tuple(frame_names)
        if promp.n_dims != dim * len(frame_names):
            raise TPProMPError(f'ProMP has {promp.n_dims} dims, expected {dim} x {len(frame_names)} frames')
        self.promp = promp
        self.frame_names = frame_names
        self.dim = int(dim)
        self.duration = float(duration)
        self.summary = dict(summary or {})

    @property
    def basis(self):
        return self.promp.basis

    @property
    def n_frames(self):
        return len(self.frame_names)

    # -- learning -------------------------------------------------------------------
    @classmethod
    def fit(cls, demos, basis=None, learner='em', **options):
        """Learn from demos (each with a pose for every frame); options go to :meth:`ProMP.fit`."""
        demos, names = _check_demos(demos)
        trajectories = [(d.phase, cls._stack_local(d.states, [d.frames[n] for n in names])) for d in demos]
        promp = ProMP.fit(trajectories, basis or Basis(), learner=learner, **options)
        summary = {**promp.summary, 'demos': [d.name for d in demos],
                   'durations_s': [d.duration for d in demos]}
        return cls(promp, names, demos[0].dim, np.mean([d.duration for d in demos]), summary)

    @classmethod
    def fit_global(cls, demos, basis=None, learner='em', **options):
        """Plain ProMP baseline: one identity frame named 'world', object poses ignored."""
        world = {'world': RigidTransform()}
        demos = [Demo(d.times, d.states, world, d.name) if isinstance(d, Demo) else d for d in demos]
        return cls.fit(demos, basis, learner, **options)

    @staticmethod
    def _stack_local(states, poses):
        """World states (T, D) -> stacked frame-local states (T, D*R), x_r = M_r^T (x - c_r)."""
        D = states.shape[1]
        parts = []
        for pose in poses:
            M, c = pose.state_map(D)
            parts.append((states - c) @ M)
        return np.concatenate(parts, axis=1)

    # -- prediction -------------------------------------------------------------------
    def _maps(self, frame_poses):
        poses = check_frame_poses(frame_poses, self.frame_names)
        maps = [p.state_map(self.dim) for p in poses]
        return np.stack([m for m, _ in maps]), np.stack([c for _, c in maps])   # (R, D, D), (R, D)

    def predict_frames(self, frame_poses, phases):
        """Each frame's marginal mapped to the world: means (T, R, D), covariances (T, R, D, D)."""
        M, c = self._maps(frame_poses)
        mean, cov = self.promp.marginal(phases, block=self.dim)                 # (T, R*D), (T, R, D, D)
        mean = np.einsum('rde,tre->trd', M, mean.reshape(len(mean), self.n_frames, self.dim)) + c
        cov = M @ cov @ np.swapaxes(M, -1, -2)
        return mean, cov

    def predict(self, frame_poses, phases):
        """World-frame mean (T, D) and covariance (T, D, D): the frames fused by the product of Gaussians."""
        return product_of_gaussians(*self.predict_frames(frame_poses, phases))

    # -- via-points -------------------------------------------------------------------
    def condition(self, frame_poses, via_points):
        """A new model conditioned on world-frame via-points for this scene (eq. 10-11).

        Each via-point is mapped into every frame with the given poses; the
        returned model's predictions are meant for the same frame poses.
        """
        via_points = list(via_points)
        if not via_points:
            raise TPProMPError('condition: no via-points given')
        M, c = self._maps(frame_poses)
        R, D = self.n_frames, self.dim
        phases, values, covs, observed = [], [], [], []
        for i, vp in enumerate(via_points):
            state, cov, mask = self._via_state(vp, i)
            local = np.einsum('rde,rd->re', M, state - c)                      # M_r^T (x - c_r)
            local_cov = np.swapaxes(M, -1, -2) @ cov @ M
            phases.append(vp.phase)
            values.append(local.reshape(-1))
            full = np.zeros((R * D, R * D))
            for r in range(R):
                full[r * D:(r + 1) * D, r * D:(r + 1) * D] = local_cov[r]
            covs.append(full)
            observed.append(np.tile(mask, R))
        check_phases(phases, 'via-point phases')
        promp = self.promp.condition(np.array(phases), np.array(values), np.array(covs), np.array(observed))
        summary = {**self.summary, 'conditioned_on': len(via_points) + self.summary.get('conditioned_on', 0)}
        return TPProMP(promp, self.frame_names, self.dim, self.duration, summary)

    def _via_state(self, vp, i):
        """World state (D,), covariance (D, D) and observed mask (D,) of via-point i."""
        what = f'via-point {i}'
        check_phases([vp.phase], f'{what} phase')
        D = self.dim
        state, cov, mask = np.zeros(D), np.eye(D), np.zeros(D, bool)
        state[:3] = self._vector(vp.position, 3, f'{what} position')
        cov[:3, :3] = self._covariance(vp.cov, vp.std, 3, f'{what} position')
        mask[:3] = True
        if vp.orientation is not None:
            if D != 7:
                raise TPProMPError(f'{what}: has an orientation but the model is position-only ({D}-D)')
            q = self._vector(vp.orientation, 4, f'{what} orientation')
            if abs(np.linalg.norm(q) - 1.0) > 1e-3:
                raise TPProMPError(f'{what} orientation: norm {np.linalg.norm(q):.4g}, expected a unit (x, y, z, w)')
            state[3:] = q / np.linalg.norm(q)
            cov[3:, 3:] = self._covariance(vp.orientation_cov, vp.orientation_std, 4, f'{what} orientation')
            mask[3:] = True
        return state, cov, mask

    @staticmethod
    def _vector(v, n, what):
        v = np.asarray(v, dtype=float).reshape(-1)
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise TPProMPError(f'{what}: expected {n} finite numbers, got {np.asarray(v).tolist()}')
        return v

    @staticmethod
    def _covariance(cov, std, n, what):
        if (cov is None) == (std is None):
            raise CovarianceError(f'{what}: give exactly one of a covariance or a scalar std')
        if std is not None:
            std = float(std)
            if not (np.isfinite(std) and std > 0):
                raise CovarianceError(f'{what}: std must be a positive number of metres, got {std}')
            return std ** 2 * np.eye(n)
        cov = np.asarray(cov, dtype=float)
        if cov.shape != (n, n) or not np.all(np.isfinite(cov)):
            raise CovarianceError(f'{what}: covariance must be a finite {n}x{n} matrix, got shape {cov.shape}')
        if not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-15):
            raise CovarianceError(f'{what}: covariance is not symmetric')
        if np.linalg.eigvalsh(cov).min() <= 0:
            raise CovarianceError(f'{what}: covariance is singular or not positive definite')
        return cov

    # -- model files ------------------------------------------------------------------
    def save(self, path):
        """Write the model to one .npz file atomically (temp file in the same folder + rename)."""
        meta = {'format': MODEL_FORMAT, 'version': MODEL_VERSION, 'frame_names': list(self.frame_names),
                'dim': self.dim, 'state_layout': STATE_LAYOUTS[self.dim], 'duration_s': self.duration,
                'basis': self.basis.to_dict(), 'units': {'position': 'm', 'time': 's', 'quaternion': 'x y z w'},
                'training_summary': self.summary}
        path = os.fspath(path)
        folder = os.path.dirname(os.path.abspath(path))
        fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(path) + '.', suffix='.tmp', dir=folder)
        try:
            with os.fdopen(fd, 'wb') as f:
                np.savez(f, meta=np.array(json.dumps(meta)), mean_w=self.promp.mean, cov_w=self.promp.cov,
                         noise_var=self.promp.noise_var)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        return path

    @classmethod
    def load(cls, path):
        """Read a model file; anything unreadable or inconsistent raises :class:`ModelFileError`."""
        path = os.fspath(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in ('meta', 'mean_w', 'cov_w', 'noise_var')}
        except FileNotFoundError:
            raise ModelFileError(f'{path}: no such model file') from None
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:
            raise ModelFileError(f'{path}: not a readable tp_promp_ros model file ({type(e).__name__}: {e})') from None
        try:
            meta = json.loads(str(arrays['meta']))
        except (ValueError, TypeError) as e:
            raise ModelFileError(f'{path}: metadata is not valid JSON ({e})') from None
        if not isinstance(meta, dict) or meta.get('format') != MODEL_FORMAT:
            raise ModelFileError(f'{path}: not a {MODEL_FORMAT} file')
        if meta.get('version') != MODEL_VERSION:
            raise ModelFileError(f'{path}: model format version {meta.get("version")!r} is not supported '
                                 f'(this build reads version {MODEL_VERSION})')
        try:
            basis = Basis.from_dict(meta['basis'])
            promp = ProMP(basis, arrays['mean_w'], arrays['cov_w'], arrays['noise_var'])
            np.linalg.cholesky(promp.cov)
            return cls(promp, meta['frame_names'], meta['dim'], meta['duration_s'], meta.get('training_summary'))
        except (KeyError, TypeError, TPProMPError, np.linalg.LinAlgError) as e:
            raise ModelFileError(f'{path}: inconsistent model contents ({type(e).__name__}: {e})') from None
