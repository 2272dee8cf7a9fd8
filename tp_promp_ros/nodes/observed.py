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
The predictor's observed gripper: motion start and rest, the samples, re-estimation; ROS-free.

:class:`Follower` takes the gripper poses of ``observed_topic`` (each already read and checked
by :func:`.scene.read_pose`: fixed frame, finite, unit quaternion) in stamp order.  At rest it
waits until the gripper is more than ``observed_motion_threshold`` m from where it rests (its
oldest sample of the last ``observed_rest_time`` s: a rest that crept a few mm is where it crept
to); the motion then started at the newest earlier sample within half that distance of the rest
position (the last one still at rest), and every sample from there on is observed, its time
the stamp difference (s) plus the model's :func:`onset` (where its mean path is as far from its
start: the model's time base).  The motion ends when the gripper has stayed within the
threshold of its newest position for ``observed_rest_time`` s of stamps, when an object moves
(the scene the motion was observed in changed: beyond ``min_motion`` / ``min_rotation`` and 4
times the object's jitter, measured on its stream) or when no gripper pose came for
``pose_timeout`` s (:meth:`Follower.left`; the predictor also checks it on a timer, for when
nothing else arrives); a motion left while under way is not followed again from phase 0 at
the next pose: a new one starts once the gripper has rested.  A pose
stamped as the previous one (to ``STAMP_TOLERANCE``) is merged with it into their mean, as the
bag reader merges repeated stamps (:func:`~tp_promp_ros.core.demos.merge_repeated_stamps`), for
at most ``observed_rest_time`` s of the node clock (beyond, the stamp is frozen, e.g. never
set, and the pose refused).  A pose faster than ``observed_max_speed`` from the previous one
is a jump and refused, a stamp before the previous one too, and so is a pose that continues
the refused jumps (slower from their newest than from the last kept sample, whose distance the
time since it would otherwise excuse); a stamp ``observed_rest_time`` or more back starts over
(a replay restarting), and so do jumps that agree with each other (none faster than
``observed_max_speed`` from the one before) for ``observed_rest_time`` s of stamps: the pose
they jumped from was the outlier (a first pose far off, a marker swapped), or the tracker found
the gripper elsewhere, and refusing them all would stop the following for good.

Re-estimation (:meth:`Follower.observe`: ``TPProMP.observe`` on every sample of the motion, in
the object poses of its first re-estimation, its phase advanced to the node time now) is rate
limited: at most ``observed_rate`` per second of the node clock and, as its cost grows with the
samples, at most :data:`MAX_DUTY` of the node's time (the interval is at least the last
re-estimation's cost / MAX_DUTY), so the node keeps serving its other callbacks; none runs at
node time 0 (a ``use_sim_time`` node before its first ``/clock``).
Units: m, s (node clock and stamps in integer ns), quaternions (x, y, z, w).
"""

from dataclasses import replace
import math
import time
from typing import Dict, List, Optional, Tuple

import numpy as np
from tp_promp_ros.core.demos import merge_repeated_stamps, STAMP_TOLERANCE
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.observe import modes_ended, Observation

from .pacing import RateLimit
from .parameters import PREDICTION_BUDGET_S
from .scene import BadPose, change, JITTER_MULTIPLE, ObjectPose, Scene, Settings

#: Most of the node's time the re-estimations may take: the next one waits at least the last
#: one's cost divided by this.
MAX_DUTY = 0.5
#: Most samples a motion keeps: beyond, every other one is dropped (the first and the newest
#: kept) and later ones are kept at that spacing, so a motion that never rests holds bounded
#: memory, its samples still even in time; ``observe`` uses at most 16 (``MAX_OBSERVED``),
#: evenly spaced and no denser than the training demos, anyway.
MAX_SAMPLES = 1000
#: Node-clock period (s) of the predictor's check for a followed gripper gone silent
#: (:meth:`Follower.silent`): with every input silent, nothing else would end the motion.
SILENCE_CHECK_S = 0.1
#: Phases the model's mean path is read at to find its onset (:func:`onset`).
ONSET_PHASES = 101


def _jump(pose: ObjectPose, stamp_ns: int, before: ObjectPose, settings: Settings,
          what: str) -> Optional[BadPose]:
    """Return the BadPose of ``pose``, taken as stamped ``stamp_ns``, if a jump from ``before``."""
    speed = math.dist(pose.position, before.position) / ((stamp_ns - before.stamp_ns) / 1e9)
    if speed <= settings.observed_max_speed:
        return None
    return BadPose('jump', f'gripper: moved at {speed:.2f} m/s since {what}, over '
                           f'observed_max_speed {settings.observed_max_speed} m/s; ignored')


def onset(model, scene: Dict[str, RigidTransform], distance: float) -> float:
    """
    Return when the model's mean path in ``scene`` is ``distance`` m from its start (s).

    The time from the model's phase 0 at its duration, read linearly between
    :data:`ONSET_PHASES` phases; 0 if the path never goes that far.  Why: a followed motion
    starts at its last sample within ``distance`` of the rest (half
    ``observed_motion_threshold``), while the model's phase 0 is its demos' first samples,
    which may lie before the gripper left (a recording's short leading rest, which the learner
    keeps); timed from here, the motion's samples are on the model's time base.
    """
    phases = np.linspace(0.0, 1.0, ONSET_PHASES)
    mean, _ = model.predict(scene, phases)
    gone = np.linalg.norm(mean[:, :3] - mean[0, :3], axis=1)
    beyond = np.flatnonzero(gone > distance)
    if not len(beyond):
        return 0.0
    k = beyond[0]  # >= 1: the path's start is 0 m from itself
    return float(np.interp(distance, gone[k - 1:k + 1], phases[k - 1:k + 1]) * model.duration)


class Follower:
    """
    The observed gripper motion, if one is under way.

    Attributes
    ----------
    samples : list of ObjectPose
        At rest: the samples of the last ``observed_rest_time`` s (at least the newest);
        moving: every sample from the motion start on.
    moving : bool
        Whether a motion is under way.
    scene : dict of str to ObjectPose or None
        The object poses the motion is observed in (set by :meth:`observe`).
    cost_s : float
        Cost (s) of the last re-estimation.
    settling_ns : int or None
        After a motion left while under way (:meth:`stop`): the stamp (ns) from which the
        gripper has been within the threshold of one rest; a motion starts again once it has
        for ``observed_rest_time``.  None: no such wait.

    """

    def __init__(self) -> None:
        self.samples: List[ObjectPose] = []
        self.moving = False
        self.scene: Optional[Dict[str, ObjectPose]] = None
        # (model, its modes_ended and onset in the motion's scene)
        self.of_model: Optional[tuple] = None
        self.left_within = 0.0  # m: the motion started at its last sample this near the rest
        self.cost_s = self.begun = 0.0  # s; perf_counter at the last observe
        self.spacing_ns = 0  # kept samples' spacing while moving (MAX_SAMPLES)
        self.rate = RateLimit()
        # refused jumps that agree with each other: (the first one's stamp ns, the newest)
        self.jumped: Optional[Tuple[int, ObjectPose]] = None
        self.run: List[ObjectPose] = []  # the poses stamped as the newest sample, merged in it
        self.settling_ns: Optional[int] = None  # stamp from which a left motion's gripper rests

    def stop(self, rested: bool = False) -> None:
        """
        End the motion (if any): the newest sample is the new rest position.

        A motion left while under way (an object moved, silence, a new model; not ``rested``):
        the gripper is still in it, so the next motion starts only once it has rested for
        ``observed_rest_time`` (:attr:`settling_ns`), not at its next pose, from phase 0.
        """
        if self.moving:
            self.settling_ns = None if rested else self.samples[-1].stamp_ns
        self.samples, self.moving, self.scene = self.samples[-1:], False, None

    def add(self, pose: ObjectPose, settings: Settings) -> Optional[str]:
        """
        Take the next observed gripper pose; return what happened or None.

        'started', 'rested', or 'restarted ...' (a stamp far back, or jumps that agreed for
        ``observed_rest_time``: the follower then starts over at rest there).  Raises BadPose
        (kind 'jump' or 'stamp') for a pose that is refused; the state is then as before,
        but for the record of agreeing jumps.
        """
        if self.samples:
            last = self.samples[-1]
            dt = (pose.stamp_ns - last.stamp_ns) / 1e9
            if dt <= -settings.observed_rest_time:
                self._start_over([])
                return f'restarted (a stamp {-dt:.2f} s back)'
            if dt < -STAMP_TOLERANCE:
                raise BadPose('stamp', f'gripper: stamp {dt:.3f} s from the previous one, '
                                       'before it; ignored')
            if dt <= 0:
                return self._merged(pose, settings)
            jump = (_jump(pose, pose.stamp_ns, last, settings, 'the previous pose')
                    or self._continues_jumps(pose, last, settings))
            if jump:
                if self._jumps_agree(pose, settings):
                    self._start_over([pose])
                    return (f'restarted where the poses refused as jumps agreed for '
                            f'observed_rest_time {settings.observed_rest_time} s')
                raise jump
        self.jumped, self.run = None, [pose]
        if self.moving and len(self.samples) > 1 and (
                self.samples[-1].stamp_ns - self.samples[-2].stamp_ns < self.spacing_ns):
            self.samples.pop()  # the newest so far, closer to the one before than the spacing
        self.samples.append(pose)
        threshold, window_ns = settings.observed_motion_threshold, settings.observed_rest_time
        window_ns = int(window_ns * 1e9)
        if not self.moving:
            # where it rests: its oldest pose of the last observed_rest_time s (else the one
            # before this), so a rest that crept by a few mm starts its motion from where it was;
            # a move is told from the median of those poses before this one, which no one noisy
            # pose moves (told from one, a tracker's 2 mm of noise per axis started 86 false
            # motions in 10 minutes at 30 Hz; from their median 1)
            recent = [s for s in self.samples if pose.stamp_ns - s.stamp_ns <= window_ns]
            held = recent if len(recent) > 1 else self.samples[-2:]
            rest = held[0]
            centre = np.median([s.position for s in held[:-1] or held], axis=0)
            if math.dist(pose.position, centre) <= threshold:
                self.samples = recent
                if self.settling_ns is not None and (
                        pose.stamp_ns - self.settling_ns >= window_ns):
                    self.settling_ns = None  # rested: the next move is a motion again
                return None
            if self.settling_ns is not None:  # left while moving: a motion starts from a rest
                self.samples, self.settling_ns = [pose], pose.stamp_ns
                return None
            still = [i for i, s in enumerate(self.samples[:-1])
                     if math.dist(s.position, rest.position) <= threshold / 2
                     and s.stamp_ns >= rest.stamp_ns]
            self.samples, self.moving = self.samples[still[-1]:], True
            self.spacing_ns, self.left_within = 0, threshold / 2
            return 'started'
        if len(self.samples) > MAX_SAMPLES:
            self.samples = self.samples[:-1:2] + self.samples[-1:]
            self.spacing_ns = self.samples[1].stamp_ns - self.samples[0].stamp_ns
        # still since: the oldest sample from which on all are within the threshold of this one
        still = len(self.samples) - 1
        while still and math.dist(self.samples[still - 1].position, pose.position) <= threshold:
            still -= 1
        if pose.stamp_ns - self.samples[still].stamp_ns < window_ns:
            return None
        self.stop(rested=True)
        return 'rested'

    def _start_over(self, samples: List[ObjectPose]) -> None:
        """Rest from ``samples`` on (none: from the next pose), no jump nor repeat pending."""
        self.samples, self.moving, self.scene = samples, False, None
        self.jumped, self.run, self.settling_ns = None, samples[-1:], None

    def _merged(self, pose: ObjectPose, settings: Settings) -> None:
        """Merge a pose stamped as the newest sample into it (the run's mean); BadPose: a jump."""
        last = self.samples[-1]
        # a jump from the sample before, as the run's first was not
        jump = len(self.samples) > 1 and _jump(pose, last.stamp_ns, self.samples[-2], settings,
                                               'the pose before the one it shares a stamp with')
        if jump:
            raise jump
        run = (self.run or [last]) + [pose]
        frozen = (pose.received_ns - run[0].received_ns) / 1e9
        if frozen > settings.observed_rest_time:  # not a repeat: a stamp that never advances
            raise BadPose('stamp', f'gripper: {len(run)} poses over {frozen:.2f} s of the '
                                   f'node clock share one stamp (is header.stamp set?); ignored')
        state = merge_repeated_stamps(np.zeros(len(run)),
                                      [p.position + p.quaternion for p in run])[1][0]
        self.samples[-1] = ObjectPose.of(RigidTransform.from_pose(state[:3], state[3:]),
                                         state[3:], last.stamp_ns, pose.received_ns)
        self.run = run

    def _continues_jumps(self, pose: ObjectPose, last: ObjectPose,
                         settings: Settings) -> Optional[BadPose]:
        """
        Return the BadPose of ``pose`` if it continues the refused jumps rather than ``last``.

        Continues: within ``observed_max_speed`` of their newest, and slower from it than from
        the newest kept sample, whose distance a longer refusal would otherwise excuse (the
        speed from it falls as the time since it grows).
        """
        if self.jumped is None:
            return None
        newest = self.jumped[1]
        dt = (pose.stamp_ns - newest.stamp_ns) / 1e9
        if dt <= 0:
            return None
        speed = math.dist(pose.position, newest.position) / dt
        kept = math.dist(pose.position, last.position) / ((pose.stamp_ns - last.stamp_ns) / 1e9)
        if not speed <= min(settings.observed_max_speed, kept):
            return None
        return BadPose('jump', f'gripper: continues the poses refused as jumps ({speed:.2f} m/s '
                               f'from the newest, {kept:.2f} m/s from the previous kept pose); '
                               'ignored')

    def _jumps_agree(self, pose: ObjectPose, settings: Settings) -> bool:
        """Record a jump; tell whether the jumps since the last kept pose agreed long enough."""
        if self.jumped is not None:
            since_ns, newest = self.jumped
            dt = (pose.stamp_ns - newest.stamp_ns) / 1e9
            if dt > 0 and math.dist(pose.position, newest.position) <= (
                    settings.observed_max_speed * dt):
                self.jumped = since_ns, pose
                return pose.stamp_ns - since_ns >= settings.observed_rest_time * 1e9
        self.jumped = pose.stamp_ns, pose
        return False

    def times_states(self) -> tuple:
        """Return the motion's sample times (n,) s from its first and states (n, 7)."""
        start = self.samples[0].stamp_ns
        times = np.array([(s.stamp_ns - start) / 1e9 for s in self.samples])
        return times, np.array([s.position + s.quaternion for s in self.samples])

    def left(self, scene: Scene, now_ns: int, settings: Settings) -> Optional[str]:
        """
        Stop following if the scene changed or the gripper went silent; say which (None: not).

        Changed: an object of ``scene`` moved or turned since the motion's scene by more than
        min_motion / min_rotation and :data:`.scene.JITTER_MULTIPLE` times its jitter
        (:meth:`.scene.Scene.jitter`), said with how much (:func:`.scene.change`): a tracker's
        jitter must not end every motion; silent: no gripper pose for pose_timeout s of the
        node clock (``now_ns``).
        """
        if not self.moving:
            return None
        if silent := self.silent(now_ns, settings):
            reason = silent
        elif self.scene is None or not (how := change(
                scene.poses, self.scene, settings.min_motion, settings.min_rotation,
                scene.jitter())):
            return None
        else:
            reason = (f'{how} (min_motion, min_rotation or {JITTER_MULTIPLE:g}x its jitter) since '
                      'the motion began')
        self.stop()
        return reason

    def silent(self, now_ns: int, settings: Settings) -> Optional[str]:
        """Say for how long the followed gripper sent nothing, past pose_timeout (None: not)."""
        silent = (now_ns - self.samples[-1].received_ns) / 1e9 if self.moving else 0.0
        return (f'no gripper pose for {silent:.2f} s (pose_timeout {settings.pose_timeout} s)'
                if silent > settings.pose_timeout else None)

    def due(self, now_ns: int, settings: Settings) -> bool:
        """
        Tell whether a re-estimation may run now (the rate limit, :data:`MAX_DUTY`).

        Never at node time 0: a ``use_sim_time`` node before its first ``/clock`` has no time
        to stamp the rest of the motion from.
        """
        rate = settings.observed_rate
        if self.cost_s > 0:
            rate = min(rate, MAX_DUTY / self.cost_s)
        return self.moving and now_ns > 0 and self.rate.wait(now_ns, rate) == 0

    def tick(self, now_ns: int) -> None:
        """
        Count the samples received at node time 0 as received at ``now_ns``, once it is not 0.

        Received before a ``use_sim_time`` node heard its first ``/clock``, as the scene's poses
        (:meth:`.scene.Scene.tick`): their age, and the silence and the phase read from it,
        start with the clock.
        """
        if now_ns and self.samples and not self.samples[-1].received_ns:
            self.samples = [s if s.received_ns else replace(s, received_ns=now_ns)
                            for s in self.samples]

    def spent(self) -> Optional[str]:
        """
        Record the cost (s) of the update since :meth:`observe`; say why it broke the budget.

        None if it did not.  Over :data:`.parameters.PREDICTION_BUDGET_S` the next
        re-estimation waits cost / :data:`MAX_DUTY` at least (:meth:`due`).
        """
        self.cost_s = cost_s = time.perf_counter() - self.begun
        if cost_s <= PREDICTION_BUDGET_S:
            return None
        return (f'an observed update took {1e3 * cost_s:.0f} ms, over the '
                f'{1e3 * PREDICTION_BUDGET_S:.0f} ms budget: the next waits '
                f'{1e3 * cost_s / MAX_DUTY:.0f} ms at least')

    def observe(self, model, poses: Dict[str, ObjectPose], now_ns: int) -> Observation:
        """
        Re-estimate: ``model.observe`` on the motion's samples in the motion's scene.

        The samples timed from the model's :func:`onset`, made with the static end (O4) once
        per motion and model.  The Observation's phase is that of ``now_ns``: the last
        sample's, advanced at the estimated duration by the node time since it came (an update
        an object pose set off comes up to a gripper period later), so that the Path stamped
        from now starts where the gripper is now.

        ``poses``: the model's object poses now; the first re-estimation of a motion takes them
        as its scene (:meth:`transforms`, the scene of :meth:`left`), which every later one
        keeps: the objects' jitter then does not move the goal from update to update, and a
        move beyond it ends the motion.  ``now_ns``: the node clock; the caller's update ends
        with :meth:`spent`.  Raises TPProMPError if the observation fails.
        """
        self.rate.mark(now_ns)
        self.begun = time.perf_counter()
        if self.scene is None:
            self.scene, self.of_model = dict(poses), None
        scene = self.transforms()
        if self.of_model is None or self.of_model[0] is not model:  # once per motion and model
            self.of_model = model, modes_ended(model, scene), onset(model, scene,
                                                                    self.left_within)
        _, ended, since = self.of_model
        times, states = self.times_states()
        seen = model.observe(scene, since + times, states, ended=ended)
        waited = max(0.0, (now_ns - self.samples[-1].received_ns) / 1e9)
        return replace(seen, phase=min(1.0, seen.phase + waited / seen.duration))

    def transforms(self) -> Dict[str, RigidTransform]:
        """Return the scene the motion is observed in, object -> pose (set by :meth:`observe`)."""
        return {o: p.transform for o, p in (self.scene or {}).items()}
