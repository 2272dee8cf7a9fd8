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
The sizes a model may have: what loading, saving and predicting handle in about a second.

Shared by the fit (checked before fitting), the model file (checked on the
metadata before any array is read, and on each member's header) and the
learner's options, so each states the same bound.
"""

from __future__ import annotations

#: Largest array member read, in bytes (a 7-D model over 6 frames with 55 basis functions and
#: 4 components has a 170 MB cov_w); checked on the member's header before its data is read.
MAX_MEMBER_BYTES = 256 * 2**20
#: Largest weight dimension P = state dimension x frames x basis functions a model may have,
#: checked on the metadata before any array is read and by the fit before fitting.  At P = 2400
#: (e.g. 7-D over 6 frames with 57 basis functions) a load takes 0.85-1.9 s and 330 MB and a
#: first prediction 0.2 s; at 5424 (3-D, 2 frames, n_rbf 900) 6.3-8.4 s, 1.4 GB and 1.3-1.8 s
#: (bench/bench_model_bounds.py, 2 shared cores; measured on a 0.3 MB deflated file, which the
#: loader now refuses: members are read stored only).  P^2 scales the memory, P^3 the time.
MAX_WEIGHTS = 2400


def weight_dimension_problem(
    dim: int, n_frames: int, n_features: int, n_components: int = 1
) -> str | None:
    """
    Why a model of these sizes is too large, or None if it is not.

    Its weight dimension must not exceed MAX_WEIGHTS, nor its ``n_components``
    weight covariances (C, P, P) the MAX_MEMBER_BYTES of a file member.
    """
    P = dim * n_frames * n_features
    sizes = f'{dim} dims x {n_frames} frame(s) x {n_features} basis functions = {P}'
    if P > MAX_WEIGHTS:
        return (
            f'weight dimension {sizes}, more than MAX_WEIGHTS = {MAX_WEIGHTS} (what loading '
            'and predicting handle in about a second)'
        )
    if n_components * P * P * 8 > MAX_MEMBER_BYTES:
        return (
            f'{n_components} components of weight dimension {sizes}: their covariances take '
            f'{n_components * P * P * 8} bytes, more than the {MAX_MEMBER_BYTES} a model file '
            'member may have'
        )
    return None
