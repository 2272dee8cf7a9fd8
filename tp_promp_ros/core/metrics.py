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

"""Trajectory error metrics (positions in metres, quaternions (x, y, z, w))."""

import numpy as np
from numpy.typing import ArrayLike


def position_distance(p: ArrayLike, q: ArrayLike) -> np.ndarray:
    """Euclidean distance of positions (..., 3) -> (...)."""
    return np.linalg.norm(np.asarray(p, dtype=float) - np.asarray(q, dtype=float), axis=-1)


def quaternion_distance(q1: ArrayLike, q2: ArrayLike) -> np.ndarray:
    """
    Return min(|q1 - q2|, |q1 + q2|) of unit quaternions (..., 4).

    Sign-invariant, in [0, sqrt 2] (Huynh 2009).
    """
    q1 = np.asarray(q1, dtype=float)
    q2 = np.asarray(q2, dtype=float)
    return np.minimum(np.linalg.norm(q1 - q2, axis=-1), np.linalg.norm(q1 + q2, axis=-1))


def rotation_angle(q1: ArrayLike, q2: ArrayLike) -> np.ndarray:
    """
    Angle in radians, in [0, pi], of the rotation taking q1 to q2.

    For unit quaternions (..., 4).
    """
    dot = np.abs(np.sum(np.asarray(q1, dtype=float) * np.asarray(q2, dtype=float), axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))
