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
Helpers shared by the baselines and the evaluation protocol.

:func:`mean_trajectory` averages demos in normalised time, and :class:`Endpoints` places the
start and end of a new scene for methods without task frames (the TP-ProMP
paper's heuristic).

A frame-less method (a global ProMP, a DMP) cannot express the trajectory in
the objects' frames, so its start and end for a new scene are placed at
offsets from the objects: by default the start at ``start_offset`` from the
origin of the first frame (the pick object), the end at ``end_offset`` from the
origin of the last frame (the place object).  The offsets are in world axes (metres): the
objects' orientations are ignored, as a method without frames cannot use them.
By default they are the mean training offsets, mean_n (x_n(0) - b_first,n) and
mean_n (x_n(T_n) - b_last,n); any other value can be given.
"""

from dataclasses import dataclass

import numpy as np
from tp_promp_ros.core.demos import check_frame_poses
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.demos import states_at
from tp_promp_ros.core.errors import FrameError
from tp_promp_ros.core.errors import TPProMPError


def mean_trajectory(demos, phases):
    """
    Mean (len(phases), D) of the demos resampled at the same phases (time-normalised average).

    For 7-D states each demo's quaternions are first flipped into the hemisphere
    of the first demo's start orientation (q and -q are the same rotation), and
    the averaged quaternions are renormalised.
    """
    demos = list(demos)
    if not demos:
        raise TPProMPError('mean trajectory: no demos')
    if len({d.dim for d in demos}) != 1:
        raise TPProMPError(
            f'mean trajectory: demos differ in dimension {sorted({d.dim for d in demos})}')
    resampled = np.stack([states_at(d, phases) for d in demos])             # (N, T, D)
    if demos[0].dim == 7:
        flip = resampled[:, :1, 3:] @ resampled[0, 0, 3:] < 0                # (N, 1)
        resampled[:, :, 3:] *= np.where(flip, -1.0, 1.0)[..., None]
    mean = resampled.mean(axis=0)
    if demos[0].dim == 7:
        mean[:, 3:] /= np.linalg.norm(mean[:, 3:], axis=1, keepdims=True)
    return mean


@dataclass(frozen=True)
class Endpoints:
    """
    Where a frame-less method starts and ends in a scene: offsets (m, world axes) from two objects.

    start_frame / end_frame: the objects (default: the first and the last of the
    first training demo's frames).  start_offset / end_offset (3,): default the
    mean training offsets.  :meth:`fitted` fills in the defaults from the
    training demos; :meth:`positions` needs a fitted instance.
    """

    start_frame: str = None
    end_frame: str = None
    start_offset: tuple = None
    end_offset: tuple = None

    def __post_init__(self):
        for what in ('start_offset', 'end_offset'):
            value = getattr(self, what)
            if value is None:
                continue
            v = np.asarray(value, dtype=float).reshape(-1)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise TPProMPError(
                    f'{what.replace("_", " ")}: expected 3 finite numbers (metres), got {value!r}')
            object.__setattr__(self, what, tuple(float(x) for x in v))

    @property
    def is_fitted(self):
        return None not in (self.start_frame, self.end_frame, self.start_offset, self.end_offset)

    def fitted(self, demos):
        """Return a copy with every unset field taken from the training demos."""
        demos = list(demos)
        if not demos or not all(isinstance(d, Demo) for d in demos):
            raise TPProMPError('endpoints: need at least one training Demo')
        names = list(demos[0].frames)
        if not names:
            raise FrameError(
                f'demo {demos[0].name!r}: has no task frames to place the start and end from')
        start_frame = names[0] if self.start_frame is None else self.start_frame
        end_frame = names[-1] if self.end_frame is None else self.end_frame
        for d in demos:
            check_frame_poses(d.frames, [start_frame, end_frame], f'demo {d.name!r} frames')
        start = self.start_offset
        if start is None:
            start = np.mean([d.states[0, :3] - d.frames[start_frame].b for d in demos], axis=0)
        end = self.end_offset
        if end is None:
            end = np.mean([d.states[-1, :3] - d.frames[end_frame].b for d in demos], axis=0)
        return Endpoints(start_frame, end_frame, start, end)

    def positions(self, frame_poses):
        """Return the world start and end positions, each (3,) m, of scene ``frame_poses``."""
        if not self.is_fitted:
            raise TPProMPError(f'endpoints {self}: not fitted to training demos')
        first, last = check_frame_poses(frame_poses, [self.start_frame, self.end_frame])
        return first.b + np.asarray(self.start_offset), last.b + np.asarray(self.end_offset)
