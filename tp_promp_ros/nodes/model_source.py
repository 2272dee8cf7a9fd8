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
Where the predictor may load models from (its trust root), and reading one; ROS-free.

Whoever can write to the trust root chooses the model (see
:func:`tp_promp_ros.core.model_file.trusted_path`).  ``model_dir`` names it;
left empty it is the directory of ``model_path``, which must then not be a
directory every user may write to (``/tmp`` and the like: world-writable or
sticky), or any local user could serve a model of their choosing.  Only
regular files inside the root are read (no FIFO, device, or symlink out of
it), they must pass the core's validation, and the model must fit the
prediction budget (:func:`tp_promp_ros.nodes.parameters.over_budget`) with
the current ``n_points`` and ``max_via_points``.
"""

import os
import stat
from typing import Callable, Optional, Tuple

import numpy as np
from tp_promp_ros.core.errors import ModelFileError, TPProMPError
from tp_promp_ros.core.model_file import load_model, trusted_path
from tp_promp_ros.core.observe import TRUST_KEY
from tp_promp_ros.core.tppromp import PredictionPlan, TPProMP

from .parameters import component_weights, over_budget


class TrustError(TPProMPError):
    """The model directory the parameters give would be trusted by nobody sensible."""


class OverBudget(ModelFileError):
    """A model whose predictions with the current settings would exceed the work budget."""


Signature = Tuple[str, int, int, int]


def file_signature(path: str) -> Optional[Signature]:
    """
    Return (real path, inode, mtime ns, size) of a file, or None if there is none.

    It tells a rewritten model file apart.
    """
    try:
        st = os.stat(path)
    except OSError:
        return None
    return os.path.realpath(path), st.st_ino, st.st_mtime_ns, st.st_size


def read_model(path: str, root: str, n_points: int,
               max_via_points: int) -> Tuple[TPProMP, str, Optional[Signature]]:
    """
    Read the model file ``path`` from the trust root ``root``: (model, real path, signature).

    Raises ModelFileError (OverBudget when the model is too large for
    ``n_points`` and ``max_via_points``) or OSError saying why.
    """
    real = trusted_path(path, root)
    signature = file_signature(real)
    model = load_model(real, TPProMP)
    reason = over_budget(n_points, component_weights(model), max_via_points)
    if reason:
        raise OverBudget(f'{real}: {reason}; set a smaller n_points or train a smaller model')
    return model, real, signature


def shared(directory: str) -> bool:
    """Tell whether every user may create files in ``directory`` (world-writable or sticky)."""
    mode = os.stat(directory).st_mode
    return bool(mode & (stat.S_IWOTH | stat.S_ISVTX))


def trust_root(model_dir: str, model_path: str) -> Tuple[str, str]:
    """
    Return (trust root, model_path to load) from the parameters; '' root: none configured.

    With ``model_dir`` empty the root is the directory of ``model_path``
    (relative to the working directory), and model_path comes back absolute
    so it is not joined to the root a second time.  TrustError if that
    directory is shared by every user or does not exist.
    """
    if model_dir:
        return os.path.realpath(model_dir), model_path
    if not model_path:
        return '', model_path
    path = os.path.abspath(model_path)
    root = os.path.realpath(os.path.dirname(path))
    try:
        is_shared = shared(root)
    except OSError as exc:
        raise TrustError(f'model_dir is empty and the directory of model_path is unusable: '
                         f'{exc}') from None
    if is_shared:
        raise TrustError(
            f'model_dir is empty and the directory of model_path, {root}, is writable by every '
            'user (world-writable or sticky, like /tmp): any of them could choose the model; '
            'put the model in a directory of its own or set model_dir'
        )
    return root, path


class ModelSource:
    """
    The predictor's model: its trust root, the model loaded from it and its prediction plan.

    Attributes
    ----------
    root : str
        The trust root (:func:`trust_root`); '' when none is configured.
    model : TPProMP or None
        The current model.
    plan : PredictionPlan or None
        The current model's plan at the node's phases (``n_points``), built once per model and
        n_points.
    signature : tuple or None
        :func:`file_signature` of the current model's file.

    """

    def __init__(self, root: str) -> None:
        self.root = root
        self.model: Optional[TPProMP] = None
        self.plan: Optional[PredictionPlan] = None
        self.signature: Optional[Signature] = None

    def is_current(self, path: str) -> bool:
        """
        Tell whether ``path`` is the file of the current model, unchanged.

        ``path`` is resolved as :meth:`load` resolves it (in the trust root); one that is not
        trusted is not current (its load says why).
        """
        if self.model is None:
            return False
        try:
            real = trusted_path(path, self.root)
        except ModelFileError:
            return False
        return file_signature(real) == self.signature

    def load(self, path: str, phases: np.ndarray, max_via_points: int,
             check: Callable[[PredictionPlan], None]) -> TPProMP:
        """
        Read the model file ``path``, build its plan at ``phases`` (n_points,), make it current.

        ``check(plan)`` tries the plan (raising TPProMPError if a prediction fails).  Raises
        ModelFileError (OverBudget: too large for the budget) or OSError saying why; the current
        model then stays.
        """
        model, real, signature = read_model(path, self.root, len(phases), max_via_points)
        try:
            plan = model.at_phases(phases)
            check(plan)
        except TPProMPError as exc:
            raise ModelFileError(f'{real}: a prediction with this model fails: {exc}') from None
        self.model, self.plan, self.signature = model, plan, signature
        return model

    def loaded(self, path: str, topics: dict) -> str:
        """
        Return the log line of the current model loaded from ``path``, poses on ``topics``.

        It says whether the model carries an observation trust (``calibrate_observation``).
        """
        m = self.model
        trust = ('calibrated' if TRUST_KEY in m.summary
                 else 'not calibrated (README: Following an observed motion)')
        return (f'loaded model {path}: objects on {topics}, frames {list(m.frame_names)}, '
                f'{m.dim}-D, {m.n_components} mode(s), duration {m.duration:.3f} s, '
                f'observation trust {trust}')

    def ready(self, path: str) -> str:
        """Return what the READY line says of the current model (loaded from ``path``)."""
        m = self.model
        return 'no model' if m is None else (f'model={path} objects={",".join(m.object_names)} '
                                             f'frames={",".join(m.frame_names)}')

    def failure(self, exc: Exception) -> str:
        """Return the log line of a load that failed with ``exc`` (the current model stays)."""
        kept = 'no model loaded' if self.model is None else 'keeping the current model'
        return f'model load failed, {kept}: {exc}'

    def replan(self, phases: np.ndarray) -> None:
        """Build the current model's plan at ``phases`` (after an n_points change)."""
        if self.model is not None:
            self.plan = self.model.at_phases(phases)
