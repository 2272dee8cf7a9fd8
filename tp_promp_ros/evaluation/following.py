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
The remaining paths a following predictor published, scored against the recorded motion.

A recording's gripper is replayed into ``predictor_node`` (``observed_topic``) in real time;
each remaining path it publishes is scored at the moment it starts (its first pose's stamp, the
node's now): the rest of the motion is the recording from its true phase then (the newest
gripper sample sent by then, its stamp from the first one over the recording's duration, plus
the time since it was sent: the replay is in real time), and the path is read
at the phases it stands for, phase + (stamp - path start) / the estimated duration; both at
the same phases of the rest (:func:`rest_errors`), as the core's evaluation scores them.  The
scene-only path (published before the motion) is scored the same way, at its own phases 0..1.
ROS-free: the messages come in as arrays.  Units: m, s, ns (integer stamps).
"""

from dataclasses import dataclass

import numpy as np

#: Phases of the rest of the motion the paths are compared at.
N_REST = 50


def at_phases(phases, path_phases, positions):
    """Return the path's positions (P, 3) interpolated at ``phases`` (clamped at its ends)."""
    return np.column_stack([np.interp(phases, path_phases, positions[:, k]) for k in range(3)])


def rest_errors(phases, positions, truth_phases, truth, true_phase):
    """
    Return the mean and end distance (m) of a path from the truth's rest of the motion.

    The path's poses are at ``phases`` (P,), the truth's (T, 3) at ``truth_phases`` (T,);
    compared at :data:`N_REST` phases from ``true_phase`` to 1.
    """
    z = np.linspace(true_phase, 1.0, N_REST)
    gaps = np.linalg.norm(at_phases(z, phases, positions) - at_phases(z, truth_phases, truth),
                          axis=1)
    return float(gaps.mean()), float(gaps[-1])


@dataclass(frozen=True)
class Update:
    """
    One remaining path scored: its true phase, its errors and the scene-only path's (m).

    ``phase_error``: |estimated - true phase| at the path's start.
    """

    true_phase: float
    rest: float
    rest_static: float
    end: float
    end_static: float
    phase_error: float


def scored_updates(sent, paths, progress, truth, static):
    """
    Return an :class:`Update` per remaining path published during the recorded motion.

    Parameters
    ----------
    sent : list of (int, int)
        Per gripper pose of the replay, in order: (when it was published, its stamp), ns; the
        first in the clock the paths are stamped in.  The publisher's time, not the time a
        scorer's callback ran: that lags by its executor's delays, under load by more than the
        time from the first pose to the first followed path.
    paths : list of (array (P,) int, array (P, 3))
        The remaining paths: their pose stamps (ns, node clock) and positions (m).
    progress : list of (float, float)
        Each path's ~/progress: (estimated phase, estimated duration s).
    truth : array, shape (T, 3)
        The recorded motion: the positions of the first T sent poses, its phases their
        stamps from the first over the last one's (m).
    static : array, shape (S, 3)
        The scene-only path's positions, at phases 0..1.

    Returns
    -------
    list of Update
        In publishing order; paths published after the motion's last sample are left out
        (the gripper then holds still, or the replay went on).

    """
    stamps_of = np.array([stamp for _, stamp in sent[:len(truth)]], dtype=np.int64)
    sent_at = np.array([at for at, _ in sent], dtype=np.int64)
    truth_phases = (stamps_of - stamps_of[0]) / (stamps_of[-1] - stamps_of[0])
    static_phases = np.linspace(0, 1, len(static))
    out = []
    for (stamps, positions), (phase, estimated) in zip(paths, progress):
        # the newest gripper pose sent by then: the predictor cannot have seen a later one
        i = int(np.searchsorted(sent_at, stamps[0], side='right')) - 1
        if i < 0:
            raise ValueError(f'a path starts at {stamps[0]} ns, before the first gripper pose '
                             f'was sent ({sent_at[0]} ns): not one clock')
        if i >= len(truth) - 1:
            continue
        # where the recording was when the path starts: the newest sample, and the time since
        # it was sent (the predictor's phase is that of now, not of its newest sample)
        elapsed = stamps_of[i] - stamps_of[0] + (stamps[0] - sent_at[i])
        true_phase = min(1.0, float(elapsed / (stamps_of[-1] - stamps_of[0])))
        rest, end = rest_errors(phase + (stamps - stamps[0]) / 1e9 / estimated, positions,
                                truth_phases, truth, true_phase)
        rest_static, end_static = rest_errors(static_phases, static, truth_phases, truth,
                                              true_phase)
        out.append(Update(true_phase, rest, rest_static, end, end_static,
                          abs(phase - true_phase)))
    return out
