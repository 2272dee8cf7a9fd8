"""The model file: one .npz holding a fitted TP-ProMP (format 'tp_promp_ros.model').

Arrays: mixture_weights (C,), mean_w (C, P), cov_w (C, P, P), noise_var (C, M);
a JSON ``meta`` string: format version, objects, frames and their frame set
('objects', 'selected' or 'all'; since version 3), state layout, basis,
duration, units, training summary.  Versions 1 (one frame per object) and 2
(no frame set: read off the frames) still load.  Positions in metres, time in seconds,
quaternions (x, y, z, w).

Writes are atomic (temp file in the same folder + rename); reads never
unpickle, and anything unreadable or inconsistent raises
:class:`ModelFileError` with nothing half-loaded.
"""

import json
import os
import tempfile
import zipfile

import numpy as np

from .basis import Basis
from .errors import ModelFileError
from .promp import ProMP

MODEL_FORMAT = 'tp_promp_ros.model'
MODEL_VERSION = 3
STATE_LAYOUTS = {3: 'position x y z [m]', 7: 'position x y z [m] + quaternion x y z w'}


def save_model(model, path):
    """Write a TPProMP to one .npz file atomically (temp file in the same folder + rename); returns the path."""
    meta = {'format': MODEL_FORMAT, 'version': MODEL_VERSION, 'objects': list(model.object_names),
            'frames': [{'name': f.name, 'origin': f.origin, 'target': f.target} for f in model.frames],
            'frame_set': model.frame_set,
            'up': list(model.up), 'dim': model.dim, 'state_layout': STATE_LAYOUTS[model.dim],
            'duration_s': model.duration, 'basis': model.basis.to_dict(),
            'units': {'position': 'm', 'time': 's', 'quaternion': 'x y z w'}, 'training_summary': model.summary}
    arrays = {'meta': np.array(json.dumps(meta)), 'mixture_weights': model.mixture_weights,
              'mean_w': np.stack([c.mean for c in model.components]),
              'cov_w': np.stack([c.cov for c in model.components]),
              'noise_var': np.stack([c.noise_var for c in model.components])}
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    mode = os.stat(path).st_mode & 0o777 if os.path.exists(path) else 0o644
    fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(path) + '.', suffix='.tmp', dir=folder)
    try:
        with os.fdopen(fd, 'wb') as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def load_model(path, model_cls):
    """Read a model file (format version 1 to 3) into a `model_cls` (TPProMP); anything unreadable or
    inconsistent raises :class:`ModelFileError` and nothing is half-loaded."""
    path = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise ModelFileError(f'{path}: no such model file') from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise ModelFileError(f'{path}: not a readable tp_promp_ros model file ({type(e).__name__}: {e})') from None
    try:
        meta = json.loads(str(arrays['meta']))
    except (KeyError, ValueError, TypeError) as e:
        raise ModelFileError(f'{path}: metadata is missing or not valid JSON ({e})') from None
    if not isinstance(meta, dict) or meta.get('format') != MODEL_FORMAT:
        raise ModelFileError(f'{path}: not a {MODEL_FORMAT} file')
    version = meta.get('version')
    if version not in (1, 2, MODEL_VERSION):
        raise ModelFileError(f'{path}: model format version {version!r} is not supported '
                             f'(this build reads versions 1 to {MODEL_VERSION})')
    try:
        basis = Basis.from_dict(meta['basis'])
        if version == 1:                                   # one component, one frame per object
            objects = meta['frame_names']
            frames = [(n,) for n in objects]
            params = [(arrays['mean_w'], arrays['cov_w'], arrays['noise_var'])]
            weights = [1.0]
        else:
            objects = meta['objects']
            frames = [(f['origin'], f['target']) for f in meta['frames']]
            params = list(zip(arrays['mean_w'], arrays['cov_w'], arrays['noise_var']))
            weights = arrays['mixture_weights']
        frame_set = meta['frame_set'] if version >= 3 else None          # v1, v2: read off the frames
        if version >= 3 and not isinstance(frame_set, str):
            raise ValueError(f'frame_set must be a frame set name, got {frame_set!r}')
        components = []
        for mean, cov, noise in params:
            components.append(ProMP(basis, mean, cov, noise))
            np.linalg.cholesky(components[-1].cov)
        return model_cls(components, weights, frames, objects, meta['dim'], meta['duration_s'],
                         meta.get('up', (0.0, 0.0, 1.0)), meta.get('training_summary'), frame_set)
    except (KeyError, TypeError, ValueError, np.linalg.LinAlgError) as e:
        raise ModelFileError(f'{path}: inconsistent model contents ({type(e).__name__}: {e})') from None
