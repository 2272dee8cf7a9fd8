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
The predictor's inputs checked and converted, without node state: via-points, obstacles.

Via-point time rule (``~/via_points`` and ``~/condition``): a via-point's
``header.stamp`` at or after the plan's start stamp (the newest object-pose
stamp, the stamp of the first pose of ``~/path``) is absolute, so its time
from start is ``stamp - start``; an earlier stamp is already the time from
start (seconds, 0 .. duration), the form the predictor always took.  Stamps
copied from ``~/path`` or taken from the node clock therefore work as they
are.  A via-point is resolved when it arrives, against the plan current then.
Without any object pose yet (no plan start) every stamp is a time from start.
"""

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

from msg_adapters.arrays import MessageError, stamp_to_ns
from msg_adapters.ros import (obstacles_from_markers, obstacles_from_pose_array, time_to_phase,
                              via_point)
import numpy as np
from tp_promp_ros.core.demos import MAX_COORDINATE_M, MIN_STD_M, ViaPoint
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.obstacles import Obstacle

#: Distance (m) between the objects of the scene a model is tried on before any pose arrived.
PROBE_SPACING = 0.3

#: A via-point more than this many learned standard deviations (Mahalanobis) from the prediction
#: lies outside the learned variability: it is still used, with a warning.
VARIABILITY_SIGMA = 3.0


def probe_scene(model) -> Dict[str, RigidTransform]:
    """
    Object poses to try a model on before every object has a pose.

    The objects lie PROBE_SPACING apart on a line square to the model's up
    axis (so every paired frame is defined), with identity orientations.
    """
    up = np.asarray(model.up, dtype=float) / np.linalg.norm(model.up)
    side = np.cross(up, [1.0, 0.0, 0.0])
    if np.linalg.norm(side) < 0.5:
        side = np.cross(up, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    return {
        o: RigidTransform(b=PROBE_SPACING * i * side) for i, o in enumerate(model.object_names)
    }


def seconds_from_start(stamp_ns: int, start_ns: Optional[int]) -> float:
    """Return a via-point stamp as seconds from the plan start, by the module's time rule."""
    if start_ns and stamp_ns >= start_ns:
        return (stamp_ns - start_ns) / 1e9
    return stamp_ns / 1e9


def via_frame(frame: str, fixed_frame: str, what: str, notes: List[str]) -> None:
    """
    Check a via-point's frame_id.

    Empty means ``fixed_frame`` (noted), anything else must equal it.
    """
    if not frame:
        notes.append(f'{what}: empty frame_id, taken as fixed_frame {fixed_frame!r}')
    elif frame != fixed_frame:
        raise MessageError(
            f"{what}: frame_id {frame!r}, expected the object poses' frame {fixed_frame!r}"
        )


@dataclass(frozen=True)
class TimedPoint:
    """A persistent via-point: seconds from the plan start and world position (3,) in metres."""

    t: float
    position: np.ndarray


def timed_points(
    path, fixed_frame: str, start_ns: Optional[int], limit: int, notes: List[str]
) -> List[TimedPoint]:
    """
    Return the TimedPoints of a nav_msgs/Path of via-points; MessageError naming the bad pose.

    Each pose's frame_id, or the Path's when empty, must be ``fixed_frame``
    (both empty: fixed_frame, noted in ``notes``); stamps follow the time rule
    against ``start_ns``.  More than ``limit`` poses are refused.
    """
    if len(path.poses) > limit:
        raise MessageError(f'{len(path.poses)} via-points, more than max_via_points = {limit}')
    out = []
    for i, ps in enumerate(path.poses):
        what = f'via-point {i}'
        via_frame(ps.header.frame_id or path.header.frame_id, fixed_frame, what, notes)
        t = seconds_from_start(stamp_to_ns(ps.header.stamp), start_ns)
        out.append(TimedPoint(t, via_point(ps, 0.0, 1.0, what).position))
    return out


def as_via_points(points: Sequence[TimedPoint], duration: float, std: float) -> List[ViaPoint]:
    """
    Return the ViaPoints of a model lasting ``duration`` s, isotropic ``std`` (m).

    MessageError beyond it.
    """
    return [
        ViaPoint(
            phase=time_to_phase(p.t, duration, f'via-point {i}'), position=p.position, std=std
        )
        for i, p in enumerate(points)
    ]


#: Relative rounding of a float32 (GetPlan.tolerance): 1e-9 arrives as 9.99999972e-10.
FLOAT32_EPS = float(np.finfo(np.float32).eps)


def float32_std(value: float) -> float:
    """
    Return a std (m) sent as float32, snapped to the accepted range when only rounding is outside.

    A value within float32 rounding of MIN_STD_M or MAX_COORDINATE_M is that
    bound; any other value is returned as it is (and judged by the core).
    """
    if MIN_STD_M * (1 - FLOAT32_EPS) <= value < MIN_STD_M:
        return MIN_STD_M
    if MAX_COORDINATE_M < value <= MAX_COORDINATE_M * (1 + FLOAT32_EPS):
        return MAX_COORDINATE_M
    return value


def is_unset(pose_stamped) -> bool:
    """
    Return a GetPlan start / goal left as constructed (no frame_id, stamp 0, position 0).

    No via-point.
    """
    p = pose_stamped.pose.position
    return (
        not pose_stamped.header.frame_id
        and stamp_to_ns(pose_stamped.header.stamp) == 0
        and p.x == p.y == p.z == 0.0
    )


def end_via_point(
    pose_stamped,
    which: str,
    fixed_frame: str,
    duration: float,
    std: float,
    start_ns: Optional[int],
    notes: List[str],
) -> Optional[ViaPoint]:
    """
    Return the ViaPoint of a GetPlan ``start`` or ``goal`` (None when unset); MessageError if bad.

    A zero stamp puts ``start`` at phase 0 and ``goal`` at phase 1; any other
    stamp follows the time rule.
    """
    if is_unset(pose_stamped):
        return None
    frame = pose_stamped.header.frame_id
    if frame and frame != fixed_frame:
        raise MessageError(
            f"{which} frame_id {frame!r} is not the object poses' frame {fixed_frame!r}"
        )
    via_frame(frame, fixed_frame, which, notes)
    stamp_ns = stamp_to_ns(pose_stamped.header.stamp)
    if stamp_ns == 0:
        phase = 0.0 if which == 'start' else 1.0
    else:
        phase = time_to_phase(seconds_from_start(stamp_ns, start_ns), duration, which)
    return via_point(pose_stamped, phase, std, which)


def request_via_points(request, fixed_frame: str, duration: float, default_std: float,
                       start_ns: Optional[int], notes: List[str]) -> List[ViaPoint]:
    """
    Return the via-points of a GetPlan request's ``start`` and ``goal`` (those set).

    frame_id must be ``fixed_frame`` (empty: noted in ``notes``); header.stamp
    follows the time rule, 0 meaning the start for ``start`` and the end for
    ``goal``; ``tolerance`` is the via-point std in metres (0: ``default_std``).
    MessageError if bad.
    """
    tolerance = float(request.tolerance)
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise MessageError(f'tolerance must be a std >= 0 in metres, got {tolerance}')
    std = float32_std(tolerance) or default_std
    ends = [end_via_point(ps, which, fixed_frame, duration, std, start_ns, notes)
            for which, ps in (('start', request.start), ('goal', request.goal))]
    return [v for v in ends if v is not None]


def outside_variability(
    model, poses: Dict[str, RigidTransform], vias: Sequence[ViaPoint]
) -> List[Tuple[int, float]]:
    """
    Find the via-points outside the learned variability: (index, distance) pairs.

    Those farther than VARIABILITY_SIGMA learned standard deviations.
    The distance is the Mahalanobis distance of the via-point's position
    from the unconditioned prediction's position at its phase, in learned
    standard deviations, to the nearest mode.
    """
    if not vias:
        return []
    phases = np.array([v.phase for v in vias])
    positions = np.array([v.position[:3] for v in vias])
    nearest = np.full(len(vias), np.inf)
    for mode in model.predict_modes(poses, phases):
        gaps = positions - mode.mean[:, :3]
        covs = mode.cov[:, :3, :3] + 1e-12 * np.eye(3)
        d = np.sqrt(np.einsum('ki,ki->k', gaps, np.linalg.solve(covs, gaps[..., None])[..., 0]))
        nearest = np.minimum(nearest, d)
    return [(i, float(d)) for i, d in enumerate(nearest) if d > VARIABILITY_SIGMA]


def outside_warnings(what: str, model, poses: Optional[Dict[str, RigidTransform]],
                     vias: Sequence[ViaPoint]) -> List[str]:
    """Return a warning on each via-point outside the learned variability (none without poses)."""
    return [f'{what}: via-point {i} lies {distance:.1f} learned standard deviations from the '
            f'prediction, outside the learned variability (> {VARIABILITY_SIGMA:g}); used anyway'
            for i, distance in (outside_variability(model, poses, vias) if poses else ())]


def obstacle_set(msg, kind: str, fixed_frame: str, radius: float, limit: int) -> List[Obstacle]:
    """
    Return the Obstacles of a ~/obstacles message of type ``kind`` ('markers' or 'poses').

    MessageError if bad.
    """
    if kind == 'markers':
        entries = sum(m.action != m.DELETEALL for m in msg.markers)
    else:
        entries = len(msg.poses)
    if entries > limit:
        raise MessageError(f'{entries} obstacles, more than max_obstacles = {limit}')
    if kind == 'markers':
        return obstacles_from_markers(msg, fixed_frame)
    return obstacles_from_pose_array(msg, fixed_frame, radius)
