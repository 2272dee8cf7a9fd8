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
Exceptions raised by the TP-ProMP core.

Every error the core raises on bad input subclasses :class:`TPProMPError`
(itself a ``ValueError``), so callers can catch one type; the subclasses say
which part of the input was wrong.
"""


class TPProMPError(ValueError):
    """Base class of every error raised by tp_promp_ros on bad input."""


class DemoError(TPProMPError):
    """A demonstration is malformed; the message names the demo and the field."""

    def __init__(self, demo: str, field: str, problem: str) -> None:
        self.demo = demo
        self.field = field
        self.problem = problem
        super().__init__(f'demo {demo!r}, field {field!r}: {problem}')


class FrameError(TPProMPError):
    """A frame is invalid, missing, or named inconsistently."""


class PhaseError(TPProMPError):
    """A phase lies outside [0, 1] or is not finite."""


class CovarianceError(TPProMPError):
    """A covariance is not symmetric positive definite (singular, NaN, wrong shape)."""


class RangeError(TPProMPError):
    """
    A finite number lies outside the accepted input range.

    Where the arithmetic would overflow or lose all precision (see
    ``tp_promp_ros.core.demos.MAX_COORDINATE_M``).
    """


class ModelFileError(TPProMPError):
    """A model file is missing, truncated, corrupt, or of an unsupported version."""
