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
From raw recordings to a clean training set, with a report of what was done.

:class:`Pipeline` runs, per recording: glitch repair and cropping to the
motion (or splitting at rests), object poses from tracked parts, resampling
to a common time step; then, over the set: iterative 3-sigma outlier removal
on start and end points, and alignment onto the median-duration demo (DTW or
plain time normalization).  A recording that fails a step is removed, and
the :class:`Report` says which step and why.

Units: times in seconds, positions in metres, speeds in m/s, quaternions (x, y, z, w).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, NamedTuple, Sequence

import numpy as np

from .dtw import align, METHODS
from .object_pose import choose_template, MIN_SPREAD, ObjectTemplate
from .outliers import remove_outliers
from .resample import METHODS as INTERPOLATIONS
from .resample import PAPER_DT, resample
from .segmentation import Segment, Segmentation
from ..demos import Demo
from ..errors import DemoError, TPProMPError
from ..frames import RigidTransform


class PreprocessError(TPProMPError):
    """Preprocessing left fewer than ``min_demos`` demos; ``report`` says what happened to each."""

    def __init__(self, message: str, report: Report) -> None:
        self.report = report
        super().__init__(f'{message}\n{report.format()}')


@dataclass(frozen=True)
class RawDemo:
    """
    A raw recording: the gripper trajectory and an observation of every task object.

    times:   (T,) seconds, non-decreasing; repeated stamps are merged as in :class:`Demo`
             (:func:`~tp_promp_ros.core.demos.merge_repeated_stamps`).
    states:  (T, 3) gripper positions (m), or (T, 7) position + quaternion (x, y, z, w).
    objects: frame name -> the object's pose as a :class:`RigidTransform`, or its
             tracked parts as an (N, 3) array of world positions (m), an occluded
             part as a row of NaN.
    name:    names the recording in every error and in the report.
    merged:  samples merged away for repeated stamps (here, plus the number given).
    """

    times: np.ndarray
    states: np.ndarray
    objects: dict[str, Any] = field(default_factory=dict)
    name: str = 'recording'
    merged: int = 0

    def __post_init__(self) -> None:
        trajectory = Demo(self.times, self.states, {}, self.name, self.merged)
        if not isinstance(self.objects, dict) or not self.objects:
            raise DemoError(
                self.name,
                'objects',
                'expected a non-empty dict frame name -> RigidTransform or (N, 3) tracked parts',
            )
        objects = {}
        for frame, obs in self.objects.items():
            if not isinstance(obs, RigidTransform):
                obs = np.array(obs, dtype=float)
                if obs.ndim != 2 or obs.shape[1] != 3:
                    raise DemoError(
                        self.name,
                        f'objects[{frame!r}]',
                        'expected a RigidTransform or (N, 3) '
                        f'tracked parts, got shape {obs.shape}',
                    )
                obs.setflags(write=False)
            objects[frame] = obs
        object.__setattr__(self, 'times', trajectory.times)
        object.__setattr__(self, 'states', trajectory.states)
        object.__setattr__(self, 'objects', objects)
        object.__setattr__(self, 'merged', trajectory.merged)

    @property
    def trajectory(self) -> Demo:
        """Return the gripper trajectory as a :class:`Demo` without frames."""
        return Demo(self.times, self.states, {}, self.name, self.merged)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])


class Repair(NamedTuple):
    """
    One glitch sample repaired.

    Its index in the recording (after merging repeated stamps), its time (s, the recording's clock)
    and how far the repair moved its position (m).
    """

    sample: int
    time: float
    moved: float


@dataclass
class DemoReport:
    """
    What the pipeline did with one demo (one recording, or one piece of a split recording).

    Durations in seconds: ``raw`` of the whole recording, ``motion`` after
    cropping, ``final`` after alignment (None where the demo did not get
    that far).  ``alignment_cost``: mean |speed difference| (m/s) to the
    reference along the alignment.  ``repairs``: the recording's glitch samples
    repaired, as :class:`Repair` s (``glitches`` counts them).  ``merged``: samples
    of the recording merged away for repeated stamps.  ``cut_start`` / ``cut_end``: seconds of the
    recording before / after this demo (the rests cropped off, or the rest of a
    split recording).
    """

    name: str
    source: str
    raw_duration: float
    motion_duration: float | None = None
    final_duration: float | None = None
    repairs: tuple[Repair, ...] = ()
    kept: bool = True
    stage: str = ''
    reason: str = ''
    alignment_cost: float | None = None
    reference: bool = False
    merged: int = 0
    cut_start: float = 0.0
    cut_end: float = 0.0

    @property
    def glitches(self) -> int:
        return len(self.repairs)

    def remove(self, stage: str, reason: str) -> None:
        self.kept, self.stage, self.reason = False, stage, reason


def _cell(value: Any, spec: str) -> str:
    return '-' if value is None else format(value, spec)


@dataclass
class Report:
    """Per-demo rows, in recording order, and the choices made for the whole set."""

    rows: list[DemoReport]
    method: str
    dt: float
    reference: str | None = None
    outlier_rounds: int = 0
    templates: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def kept(self) -> list[str]:
        return [r.name for r in self.rows if r.kept]

    @property
    def removed(self) -> list[str]:
        return [r.name for r in self.rows if not r.kept]

    def as_dicts(self) -> list[dict[str, Any]]:
        """
        One dict per demo.

        name, source, kept, stage, reason, durations (s), glitches and their repairs (sample, time
        s, moved m), cost (m/s), reference, merged samples, seconds cut at the start and end.
        """
        return [
            {
                'name': r.name,
                'source': r.source,
                'kept': r.kept,
                'stage': r.stage,
                'reason': r.reason,
                'raw_duration_s': r.raw_duration,
                'motion_duration_s': r.motion_duration,
                'final_duration_s': r.final_duration,
                'glitches': r.glitches,
                'repairs': [
                    {'sample': g.sample, 'time_s': g.time, 'moved_m': g.moved} for g in r.repairs
                ],
                'alignment_cost_mps': r.alignment_cost,
                'reference': r.reference,
                'merged': r.merged,
                'cut_start_s': r.cut_start,
                'cut_end_s': r.cut_end,
            }
            for r in self.rows
        ]

    def format(self) -> str:  # noqa: A003, public name kept
        """Return a small text table: one line per demo, then the set-wide choices and notes."""
        header = (
            'demo',
            'kept',
            'raw [s]',
            'motion [s]',
            'final [s]',
            'glitches',
            'merged',
            'cost [m/s]',
            'removed at: reason',
        )
        lines = [
            (
                r.name + (' (ref)' if r.reference else ''),
                'yes' if r.kept else 'no',
                _cell(r.raw_duration, '.2f'),
                _cell(r.motion_duration, '.2f'),
                _cell(r.final_duration, '.2f'),
                str(r.glitches),
                str(r.merged),
                _cell(r.alignment_cost, '.4f'),
                f'{r.stage}: {r.reason}' if r.stage else '',
            )
            for r in self.rows
        ]
        widths = [max(len(row[k]) for row in [header] + lines) for k in range(len(header) - 1)]
        text = [
            '  '.join(c.ljust(w) for c, w in zip(row, widths)) + '  ' + row[-1]
            for row in [header] + lines
        ]
        text.append(
            f'{len(self.kept)} of {len(self.rows)} demos kept; alignment {self.method!r} onto '
            f'{self.reference!r}, time step {self.dt:g} s; outlier rounds: {self.outlier_rounds}'
        )
        text.extend(
            f'template for {f!r}: parts seen in {src!r}' for f, src in self.templates.items()
        )
        text.extend(self.notes)
        return '\n'.join(line.rstrip() for line in text)

    def __str__(self) -> str:
        return self.format()


@dataclass(frozen=True)
class PipelineResult:
    """
    demos: the training set (list of :class:`Demo`, times from 0 s, common timing); report.

    A :class:`Report`.
    """

    demos: list[Demo]
    report: Report


@dataclass(frozen=True)
class Pipeline:
    """
    Raw recordings -> training demos.

    segmentation:  a :class:`Segmentation` (thresholds in m/s, durations in s, glitch size in m).
    split:         split each recording at its rests into several demos instead of cropping.
    crop:          (without split) crop each recording to its motion; False keeps it whole.
    dt:            common time step (s), the paper's 0.08 by default; each demo gets equal steps of
    about dt
                   over its whole span (see :func:`~.resample.resample`).
    interpolation: positions 'linear' or 'cubic' (quaternions always slerp), for resampling and
    alignment.
    n_sigma:       outlier threshold in standard deviations; None = no outlier removal.
    outlier_frame: frame for the outlier test; None = the tightest one (see
    :func:`remove_outliers`).
    alignment:     'dtw' or 'normalize'.
    templates:     frame name -> (N, 3) parts (m) with all visible; default: of the recordings
                   that see them all, the medoid layout (:func:`~.object_pose.choose_template`),
                   whatever their order.
    position_only: frame names whose poses keep only the position (A = I), as the paper does where
                   the orientation does not matter (given or fitted to the parts).
    min_spread:    m; least spread of the visible parts off their best-fit line.
    outlier_min_set:      the outlier test runs only on sets of at least this many demos (a 3-sigma
                          test on a handful of demos mostly removes genuine ones).
    outlier_max_fraction: at most this fraction of the set (rounded down) is removed as outliers.
    min_demos:     fewest demos to end with (>= 2): outlier removal never leaves fewer, and
                   :meth:`run` raises :class:`PreprocessError` when fewer survive.
    """

    segmentation: Segmentation = Segmentation()
    split: bool = False
    crop: bool = True
    dt: float = PAPER_DT
    interpolation: str = 'linear'
    n_sigma: float = 3.0
    outlier_frame: str | None = None
    alignment: str = 'dtw'
    templates: dict | None = None
    position_only: tuple = ()
    min_spread: float = MIN_SPREAD
    outlier_min_set: int = 8
    outlier_max_fraction: float = 0.25
    min_demos: int = 2

    def __post_init__(self) -> None:
        if self.alignment not in METHODS:
            raise TPProMPError(
                f'pipeline: alignment must be one of {METHODS}, got {self.alignment!r}'
            )
        if self.interpolation not in INTERPOLATIONS:
            raise TPProMPError(
                f'pipeline: interpolation must be one of {INTERPOLATIONS}, got'
                f' {self.interpolation!r}'
            )
        if not self.min_demos >= 2:
            raise TPProMPError(f'pipeline: min_demos must be >= 2, got {self.min_demos}')
        if not self.outlier_min_set >= 3:
            raise TPProMPError(
                'pipeline: outlier_min_set must be >= 3 (the test compares each demo with '
                f'at least 2 others), got {self.outlier_min_set}'
            )
        if not 0.0 <= self.outlier_max_fraction < 1.0:
            raise TPProMPError(
                'pipeline: outlier_max_fraction must lie in [0, 1), got'
                f' {self.outlier_max_fraction}'
            )

    def run(self, recordings: Iterable[RawDemo]) -> PipelineResult:
        """
        Return a :class:`PipelineResult` from :class:`RawDemo` s.

        PreprocessError if fewer than ``min_demos`` survive.
        """
        recordings = list(recordings)
        for i, r in enumerate(recordings):
            if not isinstance(r, RawDemo):
                raise DemoError(
                    f'#{i}', 'recording', f'expected a RawDemo, got {type(r).__name__}'
                )
        names = [r.name for r in recordings]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise TPProMPError(f'pipeline: recording names must be unique, repeated: {duplicates}')
        report = Report([], self.alignment, self.dt)
        if not recordings:
            raise PreprocessError(
                f'preprocessing was given no recordings, need at least {self.min_demos}', report
            )
        pieces = self._segment(recordings, report)
        pieces = self._poses(pieces, recordings, report)
        pieces = _each(
            pieces, 'resampling', lambda row, d: resample(d, self.dt, self.interpolation)
        )
        pieces = self._outliers(pieces, report)
        demos = self._align(pieces, report)
        if len(demos) < self.min_demos:
            raise PreprocessError(
                f'preprocessing kept {len(demos)} of {len(report.rows)} demo(s), need at least '
                f'{self.min_demos}',
                report,
            )
        return PipelineResult(demos, report)

    def _segment(
        self, recordings: Sequence[RawDemo], report: Report
    ) -> list[tuple[DemoReport, Demo]]:
        """Repair glitches and crop (or split): (row, demo) per motion found."""
        pieces: list[tuple[DemoReport, Demo]] = []
        for rec in recordings:
            row = DemoReport(rec.name, rec.name, rec.duration, merged=rec.merged)
            try:
                demo, glitches = self.segmentation.repair(rec.trajectory)
                moved = np.linalg.norm(
                    demo.states[glitches, :3] - rec.states[glitches, :3], axis=1
                )
                row.repairs = tuple(
                    Repair(int(i), float(rec.times[i]), float(m)) for i, m in zip(glitches, moved)
                )
                spans = self._spans(demo)
            except DemoError as exc:
                row.remove('segmentation', str(exc))
                report.rows.append(row)
                continue
            for name, span in spans:
                start, end = demo.times[span.start], demo.times[span.stop - 1]
                piece = DemoReport(
                    name,
                    rec.name,
                    rec.duration,
                    float(end - start),
                    repairs=row.repairs,
                    merged=rec.merged,
                    cut_start=float(start - rec.times[0]),
                    cut_end=float(rec.times[-1] - end),
                )
                report.rows.append(piece)
                try:
                    # uncropped, the repaired recording as it is: a Demo built again from it
                    # would re-normalise its quaternions, moving them by an ulp
                    motion = span.cut(demo, name) if self.split or self.crop else demo
                except DemoError as exc:  # this piece goes, not its whole recording
                    piece.remove('segmentation', str(exc))
                    continue
                pieces.append((piece, motion))
        return pieces

    def _spans(self, demo: Demo) -> list[tuple[str, Segment]]:
        """(name, samples) of each demo a repaired recording makes: its motions, or one."""
        if self.split:
            return self.segmentation.pieces(demo)
        whole = Segment(0, len(demo.times))
        return [(demo.name, self.segmentation.motion(demo) if self.crop else whole)]

    def _templates(
        self, recordings: Sequence[RawDemo], frames: Iterable[str]
    ) -> dict[str, ObjectTemplate]:
        """Frame name -> ObjectTemplate for every frame observed as tracked parts."""
        templates: dict[str, ObjectTemplate] = {}
        for frame in frames:
            seen = [(r.name, r.objects[frame]) for r in recordings if frame in r.objects]
            as_parts = [not isinstance(obs, RigidTransform) for _, obs in seen]
            if not any(as_parts):
                continue
            if not all(as_parts):
                raise TPProMPError(
                    f'pipeline: object {frame!r} is given as a pose in some recordings and as '
                    'tracked parts in others; poses from parts are relative to the template, '
                    'so give it one way only'
                )
            given = (self.templates or {}).get(frame)
            templates[frame] = (
                ObjectTemplate(given, 'given')
                if given is not None
                else choose_template(seen, frame)
            )
        return templates

    def _poses(
        self, pieces: list[tuple[DemoReport, Demo]], recordings: Sequence[RawDemo], report: Report
    ) -> list[tuple[DemoReport, Demo]]:
        """
        Each demo with its frames: given poses, or poses fitted to the tracked parts (eq. 1).

        The frames are the set most recordings observe (the first such recording's order, see
        :func:`_frame_set`); a recording with another set is removed.
        """
        common, observers = _frame_set(recordings)
        frames = list(next(r.objects for r in recordings if set(r.objects) == common))
        templates = self._templates(recordings, frames)
        report.templates = {f: t.source for f, t in templates.items()}
        objects = {r.name: r.objects for r in recordings}

        def with_frames(row: DemoReport, demo: Demo) -> Demo:
            seen = objects[row.source]
            if set(seen) != common:
                raise DemoError(
                    demo.name,
                    'objects',
                    f'observes {sorted(seen)}, where {observers} of the {len(recordings)} '
                    f'recordings observe {sorted(common)}',
                )
            poses: dict[str, RigidTransform] = {}
            for f in frames:
                pose = (
                    seen[f]
                    if f not in templates
                    else templates[f].pose(seen[f], demo.name, f, self.min_spread)
                )
                poses[f] = RigidTransform(None, pose.b) if f in self.position_only else pose
            return Demo(demo.times, demo.states, poses, demo.name)

        return _each(pieces, 'object pose', with_frames)

    def _outliers(
        self, pieces: list[tuple[DemoReport, Demo]], report: Report
    ) -> list[tuple[DemoReport, Demo]]:
        """
        Pieces minus the outliers, within the limits.

        None below ``outlier_min_set`` demos, at most ``outlier_max_fraction`` of them, never fewer
        than ``min_demos`` left; each limit that holds one back is a note.
        """
        if self.n_sigma is None:
            return pieces
        n = len(pieces)
        if n < self.outlier_min_set:
            report.notes.append(
                f'outlier removal skipped: {n} demo(s), it runs on at least {self.outlier_min_set}'
            )
            return pieces
        budget = min(int(np.floor(self.outlier_max_fraction * n + 1e-9)), n - self.min_demos)
        result = remove_outliers(
            [d for _, d in pieces], self.n_sigma, self.outlier_frame, max_removed=max(budget, 0)
        )
        report.outlier_rounds = result.rounds
        spared: dict[str, list[str]] = {}
        reasons: dict[str, list[str]] = {}
        for o in result.spared:
            spared.setdefault(o.demo, []).append(o.reason)
        for demo, why in spared.items():
            report.notes.append(
                f'outlier kept: {demo!r} {"; ".join(why)}; removing it would exceed the limit of'
                f' {max(budget, 0)} of {n} demos (outlier_max_fraction'
                f' {self.outlier_max_fraction:g}, min_demos {self.min_demos})'
            )
        for o in result.outliers:
            reasons.setdefault(o.demo, []).append(o.reason)
        for row, _ in pieces:
            if row.name in reasons:
                row.remove('outliers', '; '.join(reasons[row.name]))
        return [(row, d) for row, d in pieces if row.kept]

    def _align(self, pieces: Iterable[tuple[DemoReport, Demo]], report: Report) -> list[Demo]:
        """
        Return the aligned demos.

        A demo the alignment cannot take is removed and the rest aligned again (onto their
        own reference, which a removed demo's reason then names too).  Of several, :func:`align`
        names the one needing the steepest DTW slope, and a tied reference is the one joining
        the most demos: which demos are kept depends on their content, not their order.
        """
        pieces, removed = list(pieces), []
        while pieces:
            try:
                result = align(
                    [d for _, d in pieces], self.alignment, interpolation=self.interpolation
                )
            except DemoError as exc:
                k = next(k for k, (row, _) in enumerate(pieces) if row.name == exc.demo)
                removed.append(pieces.pop(k)[0])
                removed[-1].remove('alignment', str(exc))
                continue
            for k, ((row, _), demo, warp) in enumerate(zip(pieces, result.demos, result.warps)):
                row.final_duration, row.alignment_cost, row.reference = (
                    demo.duration,
                    warp.cost,
                    k == result.reference,
                )
            report.reference = pieces[result.reference][0].name
            for row in removed:
                row.reason += f'; the others were aligned onto {report.reference!r}'
            return result.demos
        return []


def _frame_set(recordings: Sequence[RawDemo]) -> tuple[frozenset[str], int]:
    """
    Return the set of frame names most recordings observe, and how many do.

    TPProMPError, naming the recordings of each set, when two or more sets tie for the most.
    """
    groups: dict[frozenset[str], list[str]] = {}
    for r in recordings:
        groups.setdefault(frozenset(r.objects), []).append(r.name)
    most = max(len(names) for names in groups.values())
    top = sorted((sorted(s), sorted(names)) for s, names in groups.items() if len(names) == most)
    if len(top) > 1:
        # nothing in the data says which set is the task's (an object missing from some
        # recordings may be a tracking loss or a stray one tracked now and then), and input
        # order must not decide which half of the demos is dropped: the user does
        raise TPProMPError(
            f'pipeline: as many recordings ({most}) observe each of these sets of objects, so '
            'none is the one to keep: '
            + '; '.join(f'{frames} in {names}' for frames, names in top)
            + '; give every recording the same objects, or leave out the odd ones'
        )
    return frozenset(top[0][0]), most


def _each(
    pieces: Iterable[tuple[DemoReport, Demo]], stage: str, step: Callable[[DemoReport, Demo], Any]
) -> list[tuple[DemoReport, Any]]:
    """
    (row, step(demo)) for each piece.

    A DemoError removes the demo at ``stage`` with the error as reason.
    """
    out: list[tuple[DemoReport, Any]] = []
    for row, demo in pieces:
        try:
            out.append((row, step(row, demo)))
        except DemoError as exc:
            row.remove(stage, str(exc))
    return out
