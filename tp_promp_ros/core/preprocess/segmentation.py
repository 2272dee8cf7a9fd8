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
Segmentation and cropping of raw recordings to the motion (TP-ProMP sec. II-B).

A recording is cropped to where the gripper moves: as Stulp et al. crop
reaching motions from hand start to object lift, the motion is where the
gripper speed exceeds a threshold, with hysteresis (a motion must exceed
``threshold`` and lasts while the speed stays above ``rest_threshold``),
a minimum duration (shorter bursts, e.g. a twitch or an unrepaired sensor
glitch, are not motions) and a minimum rest (shorter dips below
``rest_threshold`` do not end the motion).  One long recording can also be
split at its rests into several demos.

A speed threshold alone finds a gentle start late (the speed needs a while
to clear the noise), so each boundary is then placed where the positions
leave (or reach) the rest pose: the last rest sample of a fitted
"rest, then constant acceleration" model (see :func:`_departure`).  With
0.5 mm noise at 30 Hz this puts the synthetic pick-and-place onsets and
ends within 3 samples of the truth (97 % within 2) and within 1 mm of the
rest pose; with 1 mm noise 99 % within 3 samples (the rest within 5) and
within 2 mm, where the speed threshold alone is 3 to 11 samples late.  (That
motion leaves and reaches its rests with zero acceleration, minimum jerk,
so the boundary found is on average 1.5 samples inside the motion.)

A rest lasts at least ``min_rest`` wherever it is: shorter dips inside a
motion are bridged, and a recording is only cropped at an end where its
speed stays at or below ``rest_threshold`` (or only dips above it without
exceeding ``threshold``) for at least ``min_rest``, first to last sample at
rest, right before its first motion (after its last).  A recording that is
moving from its first sample, like a short one exported from the motion
alone, is kept whole at that end: the slow start and end of a smooth motion
are part of it, not rests.  A burst shorter than ``min_duration`` is a motion
only if it moves the gripper at least ``min_travel`` (first to last sample):
a twitch or a glitch goes and comes back, the short last part of a quick
demo does not.  On 960 realistic recordings of
:mod:`tp_promp_ros.datasets.realistic` (10 - 15 Hz, DTW-export stamps, 0 -
0.1 s rests) this cuts 1 recording, by 0.25 s; the former rule (any slow
stretch at an end was a rest, no ``min_travel``) cut 48 - 65 % of them per task
by up to 0.6 s, and quick pouring demos lost their put-back after the hold.  The
0.5 - 1.5 s rests of 300 raw pick-and-place recordings (1 mm noise)
are still found within 4 samples.

Sensor glitches, spikes of one or two samples that jump away from the
motion and come back (:func:`find_glitches`), are repaired before the speed
is computed; the rule is time-scaled, so a fast motion sampled at 10 - 15 Hz
is not taken for one: on 4800 realistic recordings it changes no sample
(the former rule, a sample over 2 cm from the median of its 5 neighbours,
changed samples in 97 % of the pouring and 18 % of the pick-and-place ones).

Units: times in seconds, positions in metres, speeds in m/s, quaternions (x, y, z, w).
"""

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .resample import interpolate_states
from ..demos import Demo
from ..errors import DemoError, TPProMPError


def gripper_speed(times: ArrayLike, positions: ArrayLike, window: float = 0.1) -> np.ndarray:
    """
    Gripper speed (T,) in m/s from positions (T, 3) in metres at ``times`` (T,) in seconds.

    Central difference over about ``window`` seconds, (x[i+k] - x[i-k]) /
    (t[i+k] - t[i-k]) with k = round(window / (2 * median step)) >= 1 (one-sided
    at the ends), which averages out sensor noise and works for uneven sampling.

    Parameters
    ----------
    times : array, shape (T,)
        Sample times, seconds.
    positions : array, shape (T, 3)
        Gripper positions, metres.
    window : float
        Span of the central difference, seconds.

    Returns
    -------
    speed : array, shape (T,)
        The speed, m/s.

    """
    times = np.asarray(times, dtype=float)
    positions = np.asarray(positions, dtype=float)
    k = _half_width(times, window)
    idx = np.arange(len(times))
    hi = np.minimum(idx + k, len(times) - 1)
    lo = np.maximum(idx - k, 0)
    return np.linalg.norm(positions[hi] - positions[lo], axis=1) / (times[hi] - times[lo])


def _half_width(times: np.ndarray, window: float) -> int:
    """Return k, the samples either side of a central difference spanning ``window`` s."""
    return max(1, int(round(window / (2.0 * np.median(np.diff(times))))))


#: A spike is a run of at most this many consecutive samples.
MAX_GLITCH_RUN = 2


def _spike_excess(
    t: np.ndarray, x: np.ndarray, gap: int, threshold: float, tolerance: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    For every window of ``gap`` samples between two ends p and q = p + gap + 1.

    (p (m,), the samples between (m, gap), their excess (m, gap)), excess > 1 meaning inconsistent
    with the motion.

    A sample k is compared with the chord of the window's ends, e = x_k - x_p - (t_k - t_p) v_c,
    v_c = (x_q - x_p) / (t_q - t_p).  A genuine sample can be off the chord in two ways.  Its
    stamp may be off by up to the interval to its nearer neighbour: a shift along the chord of
    up to |v_c| min(h1, h2) (h1 = t_k - t_p, h2 = t_q - t_k).  And the velocity may change: a
    path whose velocity changes by dv once between t_p and t_q (a corner) is at most
    dv h1 h2 / (h1 + h2) off the chord at t_k (exactly that with the corner at t_k), where dv is
    the largest difference among v_c and the velocities of the segments just outside the window
    (beyond an end of the recording, unknown, taken as -v_c: the motion may have turned there).
    The excess is what is left of e after a shift of up to ``tolerance`` times the first, over
    the larger of ``threshold`` and ``tolerance`` times the second.
    """
    n = len(t)
    p = np.arange(n - gap - 1)
    q = p + gap + 1
    v_c = (x[q] - x[p]) / (t[q] - t[p])[:, None]
    before, after = np.maximum(p - 1, 0), np.minimum(q + 1, n - 1)
    v_in = np.where(
        (p > 0)[:, None],
        (x[p] - x[before]) / np.where(p > 0, t[p] - t[before], 1.0)[:, None],
        -v_c,
    )
    v_out = np.where(
        (q < n - 1)[:, None],
        (x[after] - x[q]) / np.where(q < n - 1, t[after] - t[q], 1.0)[:, None],
        -v_c,
    )
    dv = np.max(
        [
            np.linalg.norm(v_out - v_in, axis=1),
            np.linalg.norm(v_c - v_in, axis=1),
            np.linalg.norm(v_out - v_c, axis=1),
        ],
        axis=0,
    )
    k = p[:, None] + np.arange(1, gap + 1)
    h1, h2 = t[k] - t[p][:, None], t[q][:, None] - t[k]
    e = x[k] - x[p][:, None] - h1[:, :, None] * v_c[:, None]
    speed = np.linalg.norm(v_c, axis=1)
    u = v_c / np.where(speed > 0, speed, 1.0)[:, None]  # chord direction (0 for a still chord)
    along = np.einsum('mgj,mj->mg', e, u)
    across = np.linalg.norm(e - along[:, :, None] * u[:, None], axis=2)
    shift = tolerance * speed[:, None] * np.minimum(h1, h2)
    unexplained = np.hypot(np.maximum(np.abs(along) - shift, 0.0), across)
    return p, k, unexplained / np.maximum(threshold, tolerance * dv[:, None] * h1 * h2 / (h1 + h2))


def find_glitches(
    times: ArrayLike, positions: ArrayLike, threshold: float = 0.02, tolerance: float = 2.0
) -> np.ndarray:
    """
    Return indices of the spike samples of a trajectory.

    Positions (T, 3) m at strictly increasing ``times`` (T,) s.

    A spike jumps away from the motion and comes back: a run of at most
    :data:`MAX_GLITCH_RUN` samples, each inconsistent with both its neighbours
    and the local motion, i.e. more than ``threshold`` m off the chord of the
    samples around the run, beyond what the stamps and the neighbouring
    velocities explain (see :func:`_spike_excess`).  What they explain is a
    distance the motion covers in about one sample interval, so the rule
    means the same at 10 Hz as at 120 Hz: at 120 Hz it is a few mm and a 2 cm
    jump is a spike; at 10 Hz in a 1 m/s motion it is several cm, and only a
    sample further off than that is one.  ``tolerance`` = 2 allows for a
    stamp off by up to one interval, which halves or doubles a segment's
    apparent velocity.  Two spikes one sample apart are a window of 3 whose
    middle sample is consistent.  The first and last samples are never spikes
    (one neighbour only).  The strongest spike is taken first and replaced by
    its chord before the others are judged, so it does not hide or fake its neighbours.
    """
    t = np.asarray(times, dtype=float)
    x = np.array(positions, dtype=float)
    bad = np.zeros(len(t), dtype=bool)
    for _ in range(len(t)):
        best: tuple[float, tuple[Any, Any, Any] | None] = (1.0, None)
        for gap in range(1, MAX_GLITCH_RUN + 2):
            if len(t) < gap + 2:
                break
            p, k, excess = _spike_excess(t, x, gap, threshold, tolerance)
            strength = np.minimum(excess[:, 0], excess[:, -1])
            if gap > MAX_GLITCH_RUN:  # only two spikes with a good sample between
                strength = np.where((excess[:, 1:-1] > 1.0).any(axis=1), 0.0, strength)
            m = int(np.argmax(strength))
            if strength[m] > best[0]:
                best = (strength[m], (p[m], p[m] + gap + 1, k[m][excess[m] > 1.0]))
        if best[1] is None:
            break
        p, q, spikes = best[1]
        bad[spikes] = True
        x[spikes] = x[p] + ((t[spikes] - t[p]) / (t[q] - t[p]))[:, None] * (x[q] - x[p])
    return np.flatnonzero(bad)


def repair_glitches(
    demo: Demo, threshold: float = 0.02, tolerance: float = 2.0
) -> tuple[Demo, np.ndarray]:
    """
    (repaired demo, glitch sample indices).

    The spikes of :func:`find_glitches` in the gripper positions.

    A glitch sample's state is replaced by interpolating the good samples on
    either side (positions linearly, quaternions by slerp); every other sample is kept as recorded.
    """
    bad = np.zeros(len(demo.times), dtype=bool)
    bad[find_glitches(demo.times, demo.states[:, :3], threshold, tolerance)] = True
    if not bad.any():
        return demo, np.zeros(0, dtype=int)
    states = demo.states.copy()
    states[bad] = interpolate_states(demo.times[~bad], demo.states[~bad], demo.times[bad])
    return Demo(demo.times, states, demo.frames, demo.name, demo.merged), np.flatnonzero(bad)


class Segment(NamedTuple):
    """Samples [start, stop) of a recording: one motion."""

    start: int
    stop: int

    def cut(self, demo: Demo, name: str) -> Demo:
        """Return samples [start, stop) of ``demo`` as a demo named ``name`` (times kept)."""
        return Demo(
            demo.times[self.start:self.stop], demo.states[self.start:self.stop], demo.frames, name
        )


@dataclass(frozen=True)
class Segmentation:
    """
    Motion detection by gripper speed with hysteresis, minimum duration and minimum rest.

    threshold:        m/s; a motion must exceed this speed somewhere.
    rest_threshold:   m/s (< threshold); a motion extends while the speed stays above this.
    min_duration:     s; shorter motions are discarded.
    min_rest:         s; shorter rests inside a motion are bridged (and never split it), shorter
    ones at
                      the start or end of the recording are kept (it moves from its first / to its
                      last sample).
    window:           s; span of the central difference giving the speed (see
    :func:`gripper_speed`).
    glitch_threshold: m; see :func:`repair_glitches`; None = no repair.
    min_travel:       m; a burst shorter than min_duration still is a motion if it moves the
    gripper this far.
    """

    threshold: float = 0.06
    rest_threshold: float = 0.03
    min_duration: float = 0.5
    min_rest: float = 0.5
    window: float = 0.2
    glitch_threshold: float = 0.02
    min_travel: float = 0.05

    def __post_init__(self) -> None:
        if not 0 < self.rest_threshold < self.threshold:
            raise TPProMPError(
                'segmentation: need 0 < rest_threshold < threshold (m/s), got '
                f'{self.rest_threshold} and {self.threshold}'
            )
        for name in ('min_duration', 'min_rest', 'window'):
            if not getattr(self, name) >= 0:
                raise TPProMPError(
                    f'segmentation: {name} must be >= 0 seconds, got {getattr(self, name)}'
                )
        if not self.min_travel > 0:
            raise TPProMPError(f'segmentation: min_travel must be > 0 m, got {self.min_travel}')
        if self.glitch_threshold is not None and not self.glitch_threshold > 0:
            raise TPProMPError(
                'segmentation: glitch_threshold must be > 0 m or None, got'
                f' {self.glitch_threshold}'
            )

    def repair(self, demo: Demo) -> tuple[Demo, np.ndarray]:
        """
        (demo, glitch indices) after :func:`repair_glitches`.

        Or unchanged when repair is off.
        """
        if self.glitch_threshold is None:
            return demo, np.zeros(0, dtype=int)
        return repair_glitches(demo, self.glitch_threshold)

    def segments(self, demo: Demo) -> list[Segment]:
        """Return the motions of a demo, in order, as Segments; DemoError when there is none."""
        t, x = demo.times, demo.states[:, :3]
        v = gripper_speed(t, x, self.window)
        edges = np.diff(np.concatenate([[0], (v > self.rest_threshold).astype(np.int8), [0]]))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        high = np.concatenate([[0], np.cumsum(v > self.threshold)])
        moving = high[stops] - high[starts] > 0
        starts, stops = starts[moving], stops[moving]
        runs = starts, stops  # every stretch above rest_threshold that exceeds threshold
        if len(starts):
            rest = t[starts[1:]] - t[stops[:-1] - 1] >= self.min_rest
            starts = starts[np.concatenate([[True], rest])]
            stops = stops[np.concatenate([rest, [True]])]
            long_enough = (t[stops - 1] - t[starts] >= self.min_duration) | (
                np.linalg.norm(x[stops - 1] - x[starts], axis=1) >= self.min_travel
            )
            starts, stops = starts[long_enough], stops[long_enough]
        if not len(starts):
            raise DemoError(
                demo.name,
                'states',
                f'no motion: the gripper speed (max {v.max():.3g} m/s) never exceeds '
                f'{self.threshold:g} m/s for at least {self.min_duration:g} s',
            )
        n = len(t)
        lead = _half_width(t, self.window)
        t_rev, x_rev, v_rev = -t[::-1], x[::-1], v[::-1]
        out = []
        for k, (a, b) in enumerate(zip(starts, stops)):
            before = stops[k - 1] if k else 0
            after = starts[k + 1] if k + 1 < len(starts) else n
            # no rest right before the first motion (after the last), measured from its first to
            # its last
            # sample at rest: the recording moves from its first (to its last) sample, kept whole
            # at that end
            rest_from = max([r for r in runs[1] if r <= a], default=0)
            rest_to = min([r for r in runs[0] if r >= b], default=n)
            start = (
                0
                if k == 0 and t[max(a - 1, 0)] - t[rest_from] < self.min_rest
                else _departure(t, x, v, a, before, self.threshold, self.min_rest, lead)
            )
            stop = (
                n
                if k == len(starts) - 1 and t[rest_to - 1] - t[min(b, n - 1)] < self.min_rest
                else n
                - _departure(
                    t_rev, x_rev, v_rev, n - b, n - after, self.threshold, self.min_rest, lead
                )
            )
            out.append(Segment(int(start), int(stop)))
        return out

    def motion(self, demo: Demo) -> Segment:
        """Return the samples from the first motion's start to the last motion's end."""
        segments = self.segments(demo)
        return Segment(segments[0].start, segments[-1].stop)

    def crop(self, demo: Demo) -> Demo:
        """Return the demo from its first motion's start to its last motion's end (times kept)."""
        return self.motion(demo).cut(demo, demo.name)

    def pieces(self, demo: Demo) -> list[tuple[str, Segment]]:
        """Return (name, Segment) per motion, named '<name>/0', '<name>/1', ..."""
        return [(f'{demo.name}/{k}', s) for k, s in enumerate(self.segments(demo))]

    def split(self, demo: Demo) -> list[Demo]:
        """
        One demo per motion, named as :meth:`pieces` (times kept).

        DemoError naming a piece too short to be a demo; :class:`~.pipeline.Pipeline` cuts
        the pieces one by one and keeps the others.
        """
        return [s.cut(demo, name) for name, s in self.pieces(demo)]


def _departure(
    t: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    first: int,
    limit: int,
    threshold: float,
    rest: float,
    lead: int,
) -> int:
    """
    Return the last sample at rest before the motion.

    The motion is where the speed first exceeds ``threshold`` after sample ``first``.

    Leaving its rest pose x0 at t0 with some acceleration, a motion starts as
    x(t) = x0 + c (t - t0)^2 for t > t0 (x0 before).  The model is fitted by
    least squares (x0, c linear; t0 over the sample times) to the samples from
    ``rest`` seconds before ``first`` (not before ``limit``) to ``lead``
    samples after the threshold crossing, the positions the crossing speed
    was computed from.  Mirrored in time, the same gives the first sample at
    rest after a motion.
    """
    cross = first + int(np.argmax(v[first:] > threshold))
    last = min(cross + lead, len(t) - 1)
    lo = max(limit, int(np.searchsorted(t, t[first] - rest)))
    tw, xw = t[lo:last + 1], x[lo:last + 1]
    q = np.clip(tw[None, :] - tw[:, None], 0.0, None) ** 2  # q[c, i] for candidate t0 = tw[c]
    q -= q.mean(axis=1, keepdims=True)  # centring absorbs x0
    sqq = np.einsum('ci,ci->c', q, q)
    sqx = q @ (xw - xw.mean(axis=0))  # (candidates, 3)
    explained = (sqx**2).sum(axis=1) / np.where(sqq > 0, sqq, np.inf)
    return lo + int(np.argmax(explained))
