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
Settings chosen on the user's own demos: cross-validation of TP-ProMP candidates.

A candidate is a preprocessing of the recordings x a frame set x a basis size
(n_rbf Gaussian RBFs, width the centre spacing).  The demos are split into
folds (:func:`folds_of`): with up to :data:`MAX_FOLDS` demos each demo is a
fold of its own (leave-one-demo-out), with more there are MAX_FOLDS folds of
about equal size.  Which demo goes to which fold depends on the demos' content
alone (a digest of their times, states and object poses), never on their
order, and no demo is left out of the training sets or the folds.  For every
candidate and fold, the candidate is fit on the other demos -- preprocessed by
the candidate's pipeline from those recordings alone, in the order given, EM
stopped at :data:`VALIDATION_TOL` -- and predicts each held-out demo's scene
from its object poses.  The held-out error is the mean position distance (m)
between the predicted mean and the demo *as given* (the recording, minimally
processed), both at the same :data:`PHASES` phases evenly spaced on [0, 1] of
their own durations; a fold's error is the mean over its demos.  Every
candidate is scored against the same recordings at the same phases, whatever
it did to its training demos, so a preprocessing that distorts the motion (a
crop cutting off real motion, a warp to the wrong timing) pays for it.  That is
also the error of the path a predictor publishes against a new demonstration.

The folds are validated in rounds (successive halving): first
:data:`FIRST_ROUND` folds for every candidate, then twice as many for those
still in, and so on.  After each round but the last, a candidate whose mean
error over the folds so far exceeds the lowest by more than :data:`DROP_SE`
paired standard errors (at least four times ``margin``) and by more than
:data:`DROP_RATIO` times the lowest is dropped: the
choice takes candidates within ``margin`` (0.75) of them, and one that far
behind on every fold so far cannot come back but by a fluke.  A
preprocessing whose training set of a fold equals an earlier one's reuses
that one's fits there, and so does a frame set whose fit of a fold takes the
frames an earlier one's did ('selected' picking every object's own frame is
'objects' again).

Which candidate is fit on all demos: the simplest one whose mean held-out
error is within ``margin`` (default :data:`MARGIN`) standard errors of the
lowest mean, the standard error being that of the mean of the paired
fold-by-fold differences to the lowest-mean candidate.  With six demos the
mean over six folds is a noisy estimate; the lowest of 60 such means is
biased low, and its candidate is more often a lucky one than a better one, so
a simpler candidate that is as good within the noise generalises at least as
well (the one-standard-error rule of cross-validation, here with a paired
standard error).  Simplest = first in the grid's order: least preprocessing
(none, crop, dtw, crop+dtw), then fewest frames (objects, selected, all),
then fewest basis functions.  ``margin`` 0 takes the lowest mean.  The table
of candidates, their errors, the lowest mean and the choice go to the
model's summary under 'auto'.

Units: metres, seconds; positions only in the error (quaternions are ignored).
"""

from contextlib import nullcontext
from dataclasses import dataclass, field, replace
import hashlib
import itertools
import math
import time
from typing import Any, Callable, cast, Hashable, Iterable, Mapping, Sequence

import numpy as np

from .basis import Basis
from .demos import Demo, is_integer, states_at
from .errors import TPProMPError
from .frame_sets import frame_set, FRAME_SETS, FrameCache, FrameSpec, ScenePoses, UP
from .metrics import position_distance
from .parallel_folds import FoldWorkers
from .preprocess.pipeline import Pipeline, RawDemo, Report
from .tppromp import TPProMP

#: Basis sizes tried by default: 23 samples per demo make 21 RBFs already more weights than
#: samples.
N_RBFS = (5, 7, 10, 14, 21)
#: Phases on [0, 1] at which held-out errors are measured.
PHASES = 101
#: Label of the candidates that use the demos as given.
AS_GIVEN = 'none'
#: Fewest demos leave-one-demo-out works with: each fold trains on 2 or more.
MIN_DEMOS = 3
#: Most folds: up to this many demos each is a fold of its own, with more this many folds.
MAX_FOLDS = 10
#: Folds of the first round of validation; each later round doubles them (the last: all).
FIRST_ROUND = 3
#: Paired standard errors behind the lowest mean so far at which a candidate is dropped after a
#: round: four times MARGIN, and never fewer than four times the margin in use.
DROP_SE = 3.0
#: ... and more than this times the lowest mean so far.
DROP_RATIO = 1.25
#: Paired standard errors within which the simplest candidate is taken over the lowest mean:
#: chosen on realistic recordings (splits other than the benchmark's), see
#: bench/bench_selection_rule.py.
MARGIN = 0.75
#: m: EM's stopping tolerance in the fold fits (:meth:`.ProMP.fit` ``tol``; a looser one given
#: is kept); the fit on all demos keeps the given tolerance (default 1e-5 m).  The stopping
#: estimate (the last change over 1 - the ratio of the last two) counts the last change
#: itself, so a fit stops a fraction of this from where EM converges: on 6 realistic demos
#: nearly every fold fit stops at its second iteration, the fewest the rule allows, its fold
#: errors within 1.0e-4 m of EM run to convergence (bench/bench_auto_speed.py's four 6-demo
#: cases; 0.1 mm, the tolerance before, as far), far inside the paired standard errors (mm)
#: the choice is made within.  Against 0.1 mm: the same choices and rounds on 200 realistic
#: splits and bench_auto_speed's cases (fold errors within 1.3e-4 m), a fifth less time on
#: pouring.  At 1e-5 m 45-demo folds creep for 11 iterations.
VALIDATION_TOL = 1e-3

#: s: the serial fold fits of a validation's first round, estimated from its first fit, above
#: which its fits go to worker processes (``workers`` 2 or more) with max_folds demos or fewer
#: too: starting two 'spawn' workers took about 0.4 s of a validation's time here (3-D, 6
#: demos: 0.8 s in one process, 1.2 s in two), which two cores repay from about 1 s of fits.
#: The first fit is the cheapest candidate's (fewest RBFs, least preprocessing), so the round
#: takes longer than the estimate: 3-D, one mode, 6 - 10 realistic demos, 0.3 - 0.6 s
#: estimated; 7-D, two modes, 6 - 8 demos, 1.9 - 3.4 s (bench/bench_auto_speed.py --train
#: --modes 2 --orientation: 7.7 - 12.7 s to train in one process, 4.7 - 9.4 s in two).
PARALLEL_MIN_S = 1.0

#: Extra options of the fold fits: a dict, or (the candidate's fit on all demos) -> dict.
FoldOptions = Mapping[str, Any] | Callable[[TPProMP], Mapping[str, Any]] | None
#: Progress callback: (candidates done, total, the latest Score).
Progress = Callable[[int, int, 'Score'], Any] | None


def preprocessing_variants(pipeline: Pipeline = Pipeline()) -> dict[str, Pipeline | None]:
    """
    Label -> Pipeline (None = the demos as given).

    Cropping to the motion on or off x DTW alignment on or off.

    Every variant but 'none' is ``pipeline`` (its resampling step, outlier
    settings, ...) with cropping and alignment set: 'crop' (time
    normalisation), 'dtw' (whole recordings), 'crop+dtw'.
    """
    return {
        AS_GIVEN: None,
        'crop': replace(pipeline, crop=True, alignment='normalize'),
        'dtw': replace(pipeline, crop=False, alignment='dtw'),
        'crop+dtw': replace(pipeline, crop=True, alignment='dtw'),
    }


@dataclass(frozen=True)
class Candidate:
    """One setting: preprocessing label, frame set, number of RBFs."""

    preprocessing: str
    frames: str
    n_rbf: int

    @property
    def label(self) -> str:
        return f'{self.preprocessing} / {self.frames} / n_rbf {self.n_rbf}'

    def as_dict(self) -> dict[str, Any]:
        return {'preprocessing': self.preprocessing, 'frames': self.frames, 'n_rbf': self.n_rbf}


@dataclass
class Score:
    """
    A candidate's held-out errors (m), one per demo left out, its time (s).

    Or why it could not be scored.
    """

    candidate: Candidate
    fold_errors: list[float] = field(default_factory=list)
    seconds: float = 0.0
    failure: str = ''
    #: The preprocessing whose fold training sets this one's equal, so its errors were reused.
    same_as: str = ''
    #: Folds scored when it was dropped for trailing the lowest mean (0: not dropped).
    dropped_after: int = 0

    @property
    def error(self) -> float:
        """
        Return the mean held-out error in metres over the folds scored.

        inf when the candidate failed.
        """
        return (
            float(np.mean(self.fold_errors)) if self.fold_errors and not self.failure else np.inf
        )

    @classmethod
    def from_dict(cls, row: Mapping[str, Any]) -> 'Score':
        """Return the Score of a table row (:meth:`as_dict`, as a model's summary holds it)."""
        return cls(
            Candidate(row['preprocessing'], row['frames'], row['n_rbf']),
            list(row['fold_errors_m']),
            row.get('seconds', math.nan),  # model files hold no timings (model_file.TIMING_KEYS)
            row['failure'],
            row.get('same_as', ''),  # model files before twins were reused have none
            row.get('dropped_after', 0),  # nor before candidates were dropped
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            **self.candidate.as_dict(),
            'error_m': None if self.failure else self.error,
            'fold_errors_m': [float(e) for e in self.fold_errors],
            'seconds': self.seconds,
            'failure': self.failure,
            'same_as': self.same_as,
            'dropped_after': self.dropped_after,
        }


#: What the metric adds for a mixture whose count was given (:func:`held_out_error`).
NEAREST_MODE_METRIC = ' (of the mode nearest it: a mixture of the given count)'


def scores_nearest_mode(fit_options: Mapping[str, Any]) -> bool:
    """Tell whether the held-out error takes the nearest mode: a mixture's count given (>= 2)."""
    return fit_options.get('n_components') not in (None, 1)


def held_out_error(
    model: TPProMP, demo: Demo, phases: np.ndarray, nearest_mode: bool = False
) -> float:
    """
    Return the mean position distance (m) at ``phases`` of the prediction to ``demo``.

    The model predicts the mean for demo's scene (its object poses): its most probable mode,
    or with ``nearest_mode`` the mode nearest the demo.  Why the nearest for a mixture whose
    count was given: its modes are there to be told apart downstream (a via-point, an
    observed motion), and between equally probable modes the most probable is a coin toss, so
    scored by it the validation prefers settings whose fit blends the modes into one.  On 20
    realistic pouring splits (6 demos, 3 of each pour, 2 components; seeds 0 - 19) the chosen
    candidate's fit split the demos by the pours in 7 scored by the most probable mode, in 18
    by the nearest.  A count chosen by the fit (None) is scored by the most probable mode: the
    nearest of more modes would favour more.
    """
    truth = states_at(demo, phases)[:, :3]
    means = ([m.mean for m in model.predict_modes(demo.frames, phases)] if nearest_mode
             else [model.predict(demo.frames, phases)[0]])
    return float(min(position_distance(mean[:, :3], truth).mean() for mean in means))


def preprocess(
    pipeline: Pipeline | None, demos: Iterable[Demo]
) -> tuple[list[Demo], Report | None]:
    """
    Return the training set made from ``demos`` by ``pipeline``, and its Report.

    ``pipeline`` None takes the demos as given (and the Report is None).
    """
    if pipeline is None:
        return list(demos), None
    result = pipeline.run([RawDemo(d.times, d.states, d.frames, d.name, d.merged)
                           for d in demos])
    return result.demos, result.report


def format_table(
    rows: Sequence[Mapping[str, Any]], chosen: Mapping[str, Any] | None = None
) -> list[str]:
    """
    Candidate rows (:meth:`Score.as_dict`) as text lines.

    preprocessing, frames, n_rbf, mean and worst held-out error (mm), time (s), and the failure or
    the mark of the ``chosen`` one (a dict with the candidate's preprocessing, frames and n_rbf).
    """
    keys = ('preprocessing', 'frames', 'n_rbf')
    pick = None if chosen is None else tuple(chosen[k] for k in keys)
    lines = [
        f'{"preprocessing":13s} {"frames":9s} {"n_rbf":>5s} {"mean [mm]":>9s} {"worst [mm]":>10s} '
        f'{"time [s]":>8s}'
    ]
    for r in rows:
        errors = (
            f'{"failed":>9s} {"":>10s}'
            if r['failure']
            else f'{1e3 * r["error_m"]:9.2f} {1e3 * max(r["fold_errors_m"]):10.2f}'
        )
        mark = '  <- chosen' if tuple(r[k] for k in keys) == pick else ''
        if r.get('same_as'):  # model files before twins were reused have no 'same_as'
            mark += f'  (the same training demos as {r["same_as"]})'
        if r.get('dropped_after'):  # nor before candidates were dropped
            mark += f'  (dropped after {r["dropped_after"]} folds: behind the lowest mean)'
        seconds = r.get('seconds', math.nan)  # a model file's table has none
        lines.append(
            f'{r["preprocessing"]:13s} {r["frames"]:9s} {r["n_rbf"]:5d} {errors}'
            + (f' {seconds:8.2f}' if math.isfinite(seconds) else f' {"-":>8s}')
            + (f'  {r["failure"]}' if r['failure'] else mark)
        )
    return lines


def describe(auto: Mapping[str, Any]) -> list[str]:
    """Return a model's summary['auto'] as text lines: metric, candidate table, choice."""
    c = auto['chosen']
    lines = [f'auto: {auto["metric"]}'] + format_table(auto['candidates'], c)
    low = auto.get('lowest_mean', c)  # model files before the rule hold no 'lowest_mean'
    if low != c:
        label = Candidate(low['preprocessing'], low['frames'], low['n_rbf']).label
        lines.append(f'auto: lowest mean {label}: {1e3 * low["error_m"]:.2f} mm; {auto["rule"]}')
    return lines + [
        f'auto: chose preprocessing {c["preprocessing"]}, frames {c["frames"]}, n_rbf'
        f' {c["n_rbf"]}: {1e3 * c["error_m"]:.2f} mm held-out error; {len(auto["candidates"])}'
        f' candidates' + (f' in {auto["seconds"]:.1f} s' if 'seconds' in auto else '')
    ]


class ProgressLines:
    """
    A :func:`validate` progress callback that says.

    At most every ``every_s`` seconds and at the end, how many candidates are done (how many of
    them dropped after their first folds) and the best of those scored on every fold so far, to
    ``say`` (a callable taking a line of text).
    """

    def __init__(self, say: Callable[[str], Any], every_s: float = 1.0) -> None:
        self.say, self.every_s = say, every_s
        self.start = self.last = time.perf_counter()
        self.best: Score | None = None
        self.dropped = 0

    def __call__(self, done: int, total: int, score: Score) -> None:
        self.dropped += bool(score.dropped_after)
        if not score.dropped_after and (self.best is None or score.error < self.best.error):
            self.best = score
        now = time.perf_counter()
        if done == total or now - self.last >= self.every_s:
            self.last = now
            best = (
                f'{self.best.candidate.label}: {1e3 * self.best.error:.2f} mm'
                if self.best is not None and np.isfinite(self.best.error)
                else 'none scored on every fold yet'
            )
            dropped = f', {self.dropped} dropped after their first folds' if self.dropped else ''
            self.say(
                f'auto: {done}/{total} candidates validated in {now - self.start:.1f} s{dropped};'
                f' best so far {best}'
            )


def demo_digest(demo: Demo) -> str:
    """
    Return a digest of a demo's content: its times, states and object poses.

    Not its name nor its place in a list: the fold a demo goes to (:func:`folds_of`) does not
    change when the demos are given in another order or renamed.
    """
    h = hashlib.sha256()
    for a in (demo.times, demo.states):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    for name in sorted(demo.frames):
        pose = demo.frames[name]
        h.update(name.encode())
        h.update(np.ascontiguousarray(pose.A, dtype=float).tobytes())
        h.update(np.ascontiguousarray(pose.b, dtype=float).tobytes())
    return h.hexdigest()


def folds_of(demos: Sequence[Demo], max_folds: int = MAX_FOLDS) -> list[list[int]]:
    """
    Return each fold's held-out demos (indices into ``demos``, ascending), in validation order.

    min(len(demos), max_folds) folds: the demos sorted by :func:`demo_digest` (equal content by
    name), fold j holds every K-th of that order from the j-th.  Up to max_folds demos, each is a
    fold of its own (leave-one-demo-out); every demo is in exactly one fold.
    """
    order = sorted(range(len(demos)), key=lambda i: (demo_digest(demos[i]), demos[i].name))
    k = min(len(demos), max_folds)
    return [sorted(order[j::k]) for j in range(k)]


def _fewest_trained(n_demos: int, max_folds: int) -> int:
    """Return how many demos the smallest training set of :func:`folds_of` holds."""
    return n_demos - math.ceil(n_demos / min(n_demos, max_folds))


def _fold_failure(held_out: Sequence[Demo], error: TPProMPError) -> str:
    """Return why a fold failed: the demos it left out, then ``error`` on one line."""
    names = ', '.join(repr(d.name) for d in held_out)
    return f'fold {names} left out: {" ".join(str(error).split())}'


def rounds(n_folds: int) -> list[int]:
    """
    Return the folds validated by the end of each round: FIRST_ROUND, doubling, n_folds last.

    Returns
    -------
    ends : list of int
        Increasing fold counts, the last n_folds.

    """
    ends, n = [], FIRST_ROUND
    while n < n_folds:
        ends.append(n)
        n *= 2
    return ends + [n_folds]


class _Folds:
    """
    Each fold's training set per preprocessing, made once and shared by every candidate using it.

    A fold's pipeline may end with one demo fewer than the pipeline's min_demos: one is left out.
    """

    def __init__(
        self, demos: list[Demo], pipelines: Mapping[str, Pipeline | None], folds: list[list[int]]
    ) -> None:
        self.demos = demos
        self.folds = folds
        self._sets: dict[tuple[str, int], tuple[list[Demo] | None, str]] = {}
        self.pipelines = {
            label: p if p is None else replace(p, min_demos=max(2, p.min_demos - 1))
            for label, p in pipelines.items()
        }

    def held_out(self, j: int) -> list[Demo]:
        """Return fold j's held-out demos."""
        return [self.demos[i] for i in self.folds[j]]

    def training_set(self, label: str, j: int) -> tuple[list[Demo] | None, str]:
        """(demos, failure) of fold j: preprocessing ``label`` of the other demos, in order."""
        if (label, j) not in self._sets:
            out = set(self.folds[j])
            try:
                train, _ = preprocess(
                    self.pipelines[label], [d for i, d in enumerate(self.demos) if i not in out]
                )
                self._sets[label, j] = (train, '')
            except TPProMPError as e:
                self._sets[label, j] = (None, _fold_failure(self.held_out(j), e))
        return self._sets[label, j]

    def twin(self, label: str, j: int) -> str:
        """
        Return the first preprocessing whose fold-j training set equals ``label``'s.

        ``label`` itself when none before it does (a crop that finds no rest to cut, say, leaves
        'crop+dtw' the twin of 'dtw').
        """
        for other in self.pipelines:
            if other == label or _same_sets(
                self.training_set(other, j), self.training_set(label, j)
            ):
                return other
        return label


def _same_sets(a: tuple[list[Demo] | None, str], b: tuple[list[Demo] | None, str]) -> bool:
    """Whether two (demos, failure) training sets hold the same demos, or fail alike."""
    (da, fa), (db, fb) = a, b
    if da is None or db is None:
        return da is db and fa == fb
    return len(da) == len(db) and all(
        x.name == y.name
        and np.array_equal(x.times, y.times)
        and np.array_equal(x.states, y.states)
        and x.frames.keys() == y.frames.keys()
        and all(
            np.array_equal(x.frames[n].A, y.frames[n].A)
            and np.array_equal(x.frames[n].b, y.frames[n].b)
            for n in x.frames
        )
        for x, y in zip(da, db)
    )


def _fit_frames(
    demos: list[Demo], frames: str, fit_options: Mapping[str, Any]
) -> tuple[FrameSpec, ...] | None:
    """
    Return the frames a fit of frame set ``frames`` on these demos takes (:func:`.frame_set`).

    With the fit options' up axis and frame cache; None where the fit would refuse them (it says
    why) or could take another frame set than asked for (``paired_frames``).
    """
    if fit_options.get('paired_frames'):
        return None
    try:
        return frame_set(demos, tuple(demos[0].frames), frames, fit_options.get('up', UP),
                         fit_options.get('frame_cache'))[0]
    except TPProMPError:
        return None


def fit_candidate(
    model_cls: type[TPProMP],
    candidate: Candidate,
    demos: Sequence[Demo],
    poly_order: int = 3,
    **options: Any,
) -> TPProMP:
    """
    Fit ``model_cls`` with ``candidate``'s frame set and basis on these (preprocessed) demos.

    The basis has the candidate's n_rbf RBFs and ``poly_order``.
    """
    return model_cls.fit(
        demos,
        basis=Basis(candidate.n_rbf, poly_order=poly_order),
        frames=candidate.frames,
        **options,
    )


def fold_fit_error(
    model_cls: type[TPProMP], candidate: Candidate, train: Sequence[Demo],
    held_out: Sequence[Demo], phases: np.ndarray, options: Mapping[str, Any],
) -> float:
    """
    Return the mean held-out error (m) of ``candidate`` fit on a fold's training set.

    Parameters
    ----------
    model_cls : type
        TPProMP or a subclass.
    candidate : Candidate
        Its frame set and basis size (``train`` is already preprocessed).
    train, held_out : sequence of Demo
        The fold's training set and its held-out demos (as recorded).
    phases : array, shape (Z,)
        Phases on [0, 1] the held-out errors are measured at.
    options : dict
        Keyword arguments of :func:`fit_candidate`.

    Raises
    ------
    TPProMPError
        When the fit or a prediction fails; it names the held-out demos (:func:`_fold_failure`).

    """
    try:
        model = fit_candidate(model_cls, candidate, list(train), **options)
        nearest = scores_nearest_mode(options)
        return float(np.mean([held_out_error(model, d, phases, nearest) for d in held_out]))
    except TPProMPError as e:
        raise TPProMPError(_fold_failure(held_out, e)) from e


def dropped(scores: Sequence[Score], drop_se: float = DROP_SE) -> list[Score]:
    """
    Return the scores (on the same folds so far) too far behind the lowest mean to stay in.

    Those whose mean exceeds the lowest by more than ``drop_se`` :func:`paired_standard_error` s
    and by more than DROP_RATIO times it (a standard error from 3 folds can be small by
    chance); failed ones (or of no finite mean) are out anyway and not among them.
    """
    scored = [s for s in scores if np.isfinite(s.error)]
    if not scored:
        return []
    best = min(scored, key=lambda s: s.error)
    return [s for s in scored
            if s.error > DROP_RATIO * best.error
            and s.error - best.error > drop_se * paired_standard_error(s, best)]


def validate(
    model_cls: type[TPProMP],
    demos: Iterable[Demo],
    candidates: Sequence[Candidate],
    pipelines: Mapping[str, Pipeline | None],
    fit_options: Mapping[str, Any],
    fold_options: FoldOptions = None,
    progress: Progress = None,
    phases: int = PHASES,
    max_folds: int = MAX_FOLDS,
    drop_se: float = DROP_SE,
    workers: int = 1,
) -> tuple[list[Score], dict[Candidate, TPProMP]]:
    """
    Cross-validated :class:`Score` of every candidate, in order, and their fits on all demos.

    Folds :func:`folds_of` (``max_folds``), validated in :func:`rounds`; after each round but
    the last the :func:`dropped` ones (``drop_se``) stop, with the folds they have
    (``dropped_after``).  A candidate whose preprocessing's training set of a fold equals an
    earlier preprocessing's (:meth:`_Folds.twin`) takes that one's fold error; when it does on
    every fold, ``same_as`` names it.  fit_options: keyword arguments of
    :func:`fit_candidate` shared by all fits.  fold_options: extra options of the fold fits
    only: a dict, or a callable (the candidate's fit on all demos) -> dict, e.g. for a warm start
    from it (which leaks nothing of the left-out demos only if the fold's EM then converges);
    with a callable every candidate is first fit on all demos.  progress: optional callable
    (candidates done, total, :class:`Score`), called as each candidate is done (scored on every
    fold, dropped or failed).  workers: with 2 or more, each round's fold fits are made in that
    many worker processes (:class:`.parallel_folds.FoldWorkers`; not with a callable
    fold_options), the same numbers as in this one, where they repay starting the processes:
    with more demos than ``max_folds``, or when the first fold fit, made here, times the first
    round's fits is over :data:`PARALLEL_MIN_S` (a 3-D model of 6 demos validates in about a
    second, a 7-D mixture of two modes in about ten).  Returns (scores, full): full maps a
    candidate to its fit on all demos, where made.
    """
    # every candidate's fold fit predicts the held-out scenes: each paired frame made once
    given = list(demos)
    demos = [replace(d, frames=ScenePoses(d.frames)) for d in given]
    z = np.linspace(0.0, 1.0, phases)
    # the folds of the demos as given, as fit_auto reports them: made again, a demo's unit
    # quaternions are normalised again, a last bit may change and with it the digest's order
    folds = _Folds(demos, pipelines, folds_of(given, max_folds))
    # the fits share the demos' frame poses and frame-local trajectories
    fit_options = {**fit_options, 'frame_cache': FrameCache()}
    fold_fit_options = {**fit_options, 'tol': max(fit_options.get('tol', 0.0), VALIDATION_TOL)}
    scores = {c: Score(c) for c in candidates}
    full: dict[Candidate, TPProMP] = {}
    extra: dict[Candidate, Mapping[str, Any]] = {}
    # (preprocessing, frames, n_rbf, fold) -> (error, failure), shared by twins
    errors: dict[tuple[str, str, int, int], tuple[float, str]] = {}
    # job (preprocessing, the frames fit, n_rbf, fold) -> (error, failure) of the first frame set
    # fit there: 'selected' that picks every object's own frame fits what 'objects' fit, to the bit
    by_frames: dict[Hashable, tuple[float, str]] = {}
    twins: dict[Candidate, set[str]] = {c: set() for c in candidates}

    def twin_key(c: Candidate, j: int) -> tuple[Candidate, tuple[str, str, int, int]]:
        """Return c with its preprocessing's fold-j twin, and the key of its fold-j error."""
        twin = replace(c, preprocessing=folds.twin(c.preprocessing, j))
        return twin, (twin.preprocessing, c.frames, c.n_rbf, j)

    def fold_job(twin: Candidate, j: int) -> tuple[list[Demo] | None, str, Hashable]:
        """
        Return twin's fold-j training set, why it has none, and the job its fit is shared as.

        The job: the frames the fit takes (:func:`_fit_frames`) where known, else the fold-j key
        of the candidate itself; with per-candidate fold options (a warm start) fits of equal
        frames differ.
        """
        train, failure = folds.training_set(twin.preprocessing, j)
        specs = (None if failure or callable(fold_options)
                 else _fit_frames(cast(list[Demo], train), twin.frames, fit_options))
        frames: Hashable = twin.frames if specs is None else specs
        return train, failure, (twin.preprocessing, frames, twin.n_rbf, j)

    # job -> a call waiting for (error, failure, seconds) of a fit started in a worker
    made: dict[Hashable, Callable[[], tuple[float, str, float]]] = {}

    def job_result(c: Candidate, twin: Candidate, train: list[Demo], j: int,
                   job: Hashable) -> tuple[float, str]:
        """Return (error, failure) of job: twin fit on fold j, by a worker, earlier or now."""
        if job in made:  # fit by a worker
            error, failure, seconds = made.pop(job)()
            scores[c].seconds += seconds
            by_frames[job] = (error, failure)
        elif job not in by_frames:
            try:
                by_frames[job] = (fold_fit_error(model_cls, twin, train, folds.held_out(j), z,
                                                 {**fold_fit_options, **extra[twin]}), '')
            except TPProMPError as e:
                by_frames[job] = (np.nan, str(e))
        # a failure too: every frame set that fits the same frames fails alike, as in one process
        return by_frames[job]

    def fold_error(c: Candidate, j: int) -> float:
        """Return c's error on fold j; raises TPProMPError where it cannot be had."""
        twin, key = twin_key(c, j)
        twins[c].add(twin.preprocessing)
        if key not in errors:
            t0 = time.perf_counter()
            train, failure, job = fold_job(twin, j)
            try:
                if failure:
                    raise TPProMPError(failure)
                if twin not in extra:
                    if callable(fold_options):
                        full[twin] = fit_candidate(
                            model_cls, twin, preprocess(pipelines[twin.preprocessing], demos)[0],
                            **fit_options
                        )
                        extra[twin] = fold_options(full[twin])
                    else:
                        extra[twin] = fold_options or {}
                error, failure = job_result(c, twin, cast(list[Demo], train), j, job)
                if failure:
                    raise TPProMPError(failure)
                errors[key] = (error, '')
            except TPProMPError as e:
                errors[key] = (np.nan, ' '.join(str(e).split()))
            scores[c].seconds += time.perf_counter() - t0
        error, failure = errors[key]
        if failure:
            raise TPProMPError(failure)
        return error

    def fit_ahead(pool: FoldWorkers, live: list[Candidate], start: int, end: int) -> None:
        """Start in pool the fits of folds start..end-1 that fold_error will ask for."""
        options = {**fold_fit_options, **cast(Mapping[str, Any], fold_options or {})}
        for c in live:
            for j in range(start, end):
                twin, key = twin_key(c, j)
                if key in errors:
                    continue
                train, failure, job = fold_job(twin, j)
                if not failure and job not in by_frames and job not in made:
                    made[job] = pool.submit(fold_fit_error, model_cls, twin,
                                            (twin.preprocessing, j), cast(list[Demo], train),
                                            folds.held_out(j), z, options)

    live, start, done = list(candidates), 0, 0
    ends = rounds(len(folds.folds))
    parallel = workers > 1 and not callable(fold_options)
    if parallel and len(demos) <= max_folds:
        # the first fit, which the first round reads back, tells whether the workers pay
        began = time.perf_counter()
        try:
            fold_error(live[0], 0)
        except TPProMPError:
            pass  # kept with its error: the round records it
        parallel = (time.perf_counter() - began) * len(live) * ends[0] > PARALLEL_MIN_S
    with FoldWorkers(workers, demos) if parallel else nullcontext() as pool:
        for end in ends:
            if pool is not None:
                fit_ahead(pool, live, start, end)
            for c in live:
                try:
                    scores[c].fold_errors += [fold_error(c, j) for j in range(start, end)]
                except TPProMPError as e:
                    scores[c].failure = str(e)
            out = [s.candidate for s in dropped([scores[c] for c in live], drop_se)]
            for c in out if end < ends[-1] else ():
                scores[c].dropped_after = end
            for c in live:
                if scores[c].failure or scores[c].dropped_after or end == ends[-1]:
                    same = twins[c] - {c.preprocessing}
                    scores[c].same_as = same.pop() if len(same) == 1 == len(twins[c]) else ''
                    done += 1
                    if progress is not None:
                        progress(done, len(candidates), scores[c])
            live = [c for c in live if not (scores[c].failure or scores[c].dropped_after)]
            start = end
    return [scores[c] for c in candidates], full


def candidate_grid(
    frame_sets: Sequence[str] = FRAME_SETS,
    n_rbfs: Sequence[int] = N_RBFS,
    preprocessings: Sequence[str] = (AS_GIVEN,),
) -> list[Candidate]:
    """
    Every combination, cheapest first.

    Preprocessing (in the given order), then frame set, then n_rbf.
    """
    for fs in frame_sets:
        if fs not in FRAME_SETS:
            raise TPProMPError(f'frame sets must be among {list(FRAME_SETS)}, got {fs!r}')
    for n in n_rbfs:
        if int(n) != n or n < 1:
            raise TPProMPError(f'n_rbf candidates must be positive integers, got {n!r}')
    cands = [
        Candidate(p, fs, int(n))
        for p in preprocessings
        for fs in frame_sets
        for n in sorted(n_rbfs)
    ]
    if not cands:
        raise TPProMPError('auto: no candidates (empty frame sets, basis sizes or preprocessings)')
    return cands


def paired_standard_error(score: Score, best: Score) -> float:
    """Return the standard error (m) of the mean fold-by-fold difference of two scores."""
    d = np.subtract(score.fold_errors, best.fold_errors)
    return float(d.std(ddof=1) / np.sqrt(d.size)) if d.size > 1 else 0.0


def ranked(scores: Sequence[Score], margin: float = MARGIN) -> list[Score]:
    """
    Return the scored candidates in the order they are tried for the fit on all demos.

    First the choice: the first of ``scores`` (in grid order, simplest first)
    whose mean error exceeds the lowest mean by at most ``margin``
    :func:`paired_standard_error` s; then the others by mean error, the
    fallbacks should the choice fail to fit on all demos.  Failed ones (or of no finite mean)
    and dropped ones are not among them.
    """
    scored = [s for s in scores if np.isfinite(s.error) and not s.dropped_after]
    if not scored:
        return []
    best = min(scored, key=lambda s: s.error)
    pick = next(
        s for s in scored if s.error - best.error <= margin * paired_standard_error(s, best)
    )
    return [pick] + sorted((s for s in scored if s is not pick), key=lambda s: s.error)


def _check_folds(n_demos: int, max_folds: int) -> None:
    """Raise TPProMPError where a fold of n_demos in max_folds would train on too few."""
    need = MIN_DEMOS - 1  # what leave-one-demo-out of MIN_DEMOS trains on
    fewest = _fewest_trained(n_demos, max_folds)
    if fewest < need:
        enough = next(n for n in itertools.count(n_demos + 1)
                      if _fewest_trained(n, max_folds) >= need)
        raise TPProMPError(
            f'auto: with max_folds {max_folds}, {n_demos} demos make folds of up to '
            f'{n_demos - fewest}, which leave {fewest} to train on, and a fold trains on {need} '
            f'or more: give max_folds {n_demos} (leave-one-demo-out) or {enough} demos or more')


def fit_auto(
    model_cls: type[TPProMP],
    demos: Iterable[Demo],
    frame_sets: Sequence[str] = FRAME_SETS,
    n_rbfs: Sequence[int] = N_RBFS,
    pipelines: Mapping[str, Pipeline | None] | None = None,
    fold_options: FoldOptions = None,
    progress: Progress = None,
    phases: int = PHASES,
    margin: float = MARGIN,
    max_folds: int = MAX_FOLDS,
    workers: int = 1,
    **fit_options: Any,
) -> tuple[TPProMP, Report | None]:
    """
    Validate every candidate, fit the chosen one on all demos: (model, its Report or None).

    demos: :class:`Demo` s as recorded (at least 3: each fold trains on 2 or
    more); they are the held-out truth.  pipelines: label -> Pipeline or None
    (as given), default only the demos as given; see
    :func:`preprocessing_variants`.  margin: paired standard errors, see
    :func:`ranked` (0 takes the lowest mean).  max_folds: see :func:`folds_of`;
    refused before validating where a fold would train on fewer than 2 demos
    (3 demos in 2 folds).
    workers: processes of the validation's fold fits, see :func:`validate`.
    fit_options go to every :func:`fit_candidate` (poly_order, learner,
    n_components, up, EM options ...); fold_options and progress: see
    :func:`validate`.  The model's summary gets 'auto': the metric, the rule,
    the folds (the names of their demos), every candidate's errors (m) and time
    (s), the lowest-mean and the chosen candidate and the total time.  Raises
    TPProMPError when no candidate can be scored.
    """
    demos = list(demos)
    if len(demos) < MIN_DEMOS:
        raise TPProMPError(
            f'auto: leave-one-demo-out needs at least {MIN_DEMOS} demos, got {len(demos)}'
        )
    if not np.isfinite(margin) or margin < 0:
        raise TPProMPError(f'auto: margin must be a finite number >= 0, got {margin!r}')
    for name, value, least in (('max_folds', max_folds, 2), ('phases', phases, 1)):
        if not (is_integer(value) and value >= least):
            raise TPProMPError(f'auto: {name} must be an int >= {least}, got {value!r}')
    _check_folds(len(demos), max_folds)
    pipelines = {AS_GIVEN: None} if pipelines is None else dict(pipelines)
    t0 = time.perf_counter()
    scores, full = validate(
        model_cls,
        demos,
        candidate_grid(frame_sets, n_rbfs, tuple(pipelines)),
        pipelines,
        fit_options,
        fold_options,
        progress,
        phases,
        max_folds,
        max(DROP_SE, 4.0 * margin),
        workers,
    )
    folds = folds_of(demos, max_folds)
    validation = (
        'leave-one-demo-out' if len(folds) == len(demos)
        else f"{len(folds)}-fold cross-validation (folds by a digest of the demos' content)"
    )
    failures: list[str] = []
    order = ranked(scores, margin)
    for score in order:
        c = score.candidate
        try:
            train, report = preprocess(pipelines[c.preprocessing], demos)
            model = full[c] if c in full else fit_candidate(model_cls, c, train, **fit_options)
        except TPProMPError as e:
            failures.append(f'{c.label}: {e}')
            continue
        lowest = min(order, key=lambda s: s.error)
        model.summary['auto'] = {
            'metric': (
                'mean position distance (m) of the predicted mean to the left-out demo as given'
                f'{NEAREST_MODE_METRIC if scores_nearest_mode(fit_options) else ""},'
                f' at {phases} phases, {validation} over {len(demos)} demos; after each round of'
                f' folds ({", ".join(map(str, rounds(len(folds))))}) the candidates more than'
                f' {max(DROP_SE, 4.0 * margin):g} paired standard errors and {DROP_RATIO:g} times'
                ' behind the lowest mean dropped'
            ),
            'rule': (
                f'the simplest candidate within {margin:g} paired standard errors of the lowest'
                ' mean (least preprocessing, then fewest frames, then fewest RBFs)'
            ),
            'folds': [[demos[i].name for i in fold] for fold in folds],
            'candidates': [s.as_dict() for s in scores],
            'lowest_mean': {**lowest.candidate.as_dict(), 'error_m': lowest.error},
            'chosen': {**c.as_dict(), 'error_m': score.error},
            'seconds': time.perf_counter() - t0,
        }
        return model, report
    reasons = failures or [f'{s.candidate.label}: {s.failure}' for s in scores[:3]]
    raise TPProMPError('auto: no candidate could be validated and fit; ' + '; '.join(reasons))
