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
Where the predictor may load models from (its trust root); ROS-free.

Whoever can write to the trust root chooses the model (see
:func:`tp_promp_ros.core.model_file.trusted_path`).  ``model_dir`` names it;
left empty it is the directory of ``model_path``, which must then not be a
directory every user may write to (``/tmp`` and the like: world-writable or
sticky), or any local user could serve a model of their choosing.
"""

import os
import stat
from typing import Tuple

from tp_promp_ros.core.errors import TPProMPError


class TrustError(TPProMPError):
    """The model directory the parameters give would be trusted by nobody sensible."""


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
