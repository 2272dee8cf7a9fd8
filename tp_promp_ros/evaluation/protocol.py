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
The TP-ProMP paper's evaluation protocol (sec. II-F).

Repeated random splits, baselines, error tables.

A split is N training demos, one validation demo and one held-out test demo
(with its ground truth: the noise-free trajectory of a synthetic demo, the
recorded demo itself for a bag).  Every method is fit on the training demos
(the validation demo is there for model selection, e.g. TP-GMM's number of
components), predicts the test scene from its object poses alone, and the
predicted mean is compared with the truth at ``n_phases`` phases evenly spaced
on [0, 1]: the position distance (m) at the start (phase 0), the middle
(phase 0.5), the end (phase 1) and averaged over all phases.  Over the
repeats each error is summarised by its mean and standard deviation; the
fit and predict wall-clock times (s) by their means.

A multi-modal model (``Method.multimodal``) predicts a list of modes, each
with ``weight``, ``mean`` (T, D) and ``cov``; it is scored twice: by the
paper's rule (the mode closest to the truth, by average error: an oracle) and
by the honest rule (the top-weighted mode).

Units: metres and seconds in the arrays, millimetres and milliseconds in the
tables; quaternions (x, y, z, w).
"""

import csv
from dataclasses import dataclass
from dataclasses import field
from dataclasses import replace
import io
import time
from typing import Callable

import numpy as np
from tp_promp_ros.core.auto import fit_auto
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.demos import states_at
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.metrics import position_distance
from tp_promp_ros.core.metrics import quaternion_distance
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.synthetic import extrapolation_split_with_truth
from tp_promp_ros.datasets.synthetic_tasks import task_split
from tp_promp_ros.datasets.synthetic_tasks import task_with_truth
from tp_promp_ros.datasets.synthetic_tasks import TASKS as SYNTHETIC_TASKS

from .baselines.common import Endpoints
from .baselines.dmp import SceneDMP
from .baselines.global_promp import ConditionedGlobalProMP
from .baselines.global_promp import VIA_STD
from .baselines.tpgmm import COMPONENT_CANDIDATES
from .baselines.tpgmm import TPGMM

N_PHASES = 101
N_REPEATS = 100
#: Training demos per split of a pool of recorded demos and of the pick-and-place task.
N_TRAIN = 6
PICK_PLACE = 'pick_place'
#: Synthetic tasks of :func:`task_splits`.
TASKS = (PICK_PLACE, *SYNTHETIC_TASKS)
#: Error columns: distance at phase 0, 0.5, 1 and the mean over all phases.
POINTS = ('start', 'middle', 'end', 'average')
#: Scoring rules of a multi-modal prediction.
RULE_CLOSEST, RULE_TOP = 'closest mode', 'top-weight mode'


class EvaluationError(TPProMPError):
    """The protocol cannot run: too few demos, a leaking split, or a method failing on a split."""


# -- splits ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Split:
    """One repeat: training demos, a validation demo, the test demo and its ground truth."""

    index: int
    train: tuple
    validation: Demo
    test: Demo
    truth: Demo


def pool_splits(demos, n_train=N_TRAIN, repeats=N_REPEATS, seed=0, truths=None):
    """
    ``repeats`` random splits of one pool of demos.

    N_train training, 1 validation, 1 test, all distinct.

    truths: the ground truth of each demo (same order), default the demos
    themselves (recorded data has no other truth).  Split i draws a random
    permutation from ``numpy.random.default_rng(seed)``'s i-th draw, so the same
    seed gives the same splits.
    """
    demos = list(demos)
    truths = demos if truths is None else list(truths)
    if len(truths) != len(demos):
        raise EvaluationError(f'{len(truths)} truths for {len(demos)} demos')
    if n_train < 2:
        raise EvaluationError(f'n_train must be at least 2, got {n_train}')
    if len(demos) < n_train + 2:
        fewer = (f'lower n_train to at most {len(demos) - 2} or record more demos'
                 if len(demos) >= 4 else
                 'record more demos: 4 at least (2 training + 1 validation + 1 test)')
        raise EvaluationError(
            f'{len(demos)} demos cannot give {n_train} training + 1 validation + 1 test demo; '
            f'{fewer}')
    _check_repeats(repeats)
    rng = np.random.default_rng(seed)
    splits = []
    for i in range(repeats):
        order = rng.permutation(len(demos))
        train, val, test = order[:n_train], order[n_train], order[n_train + 1]
        splits.append(
            Split(i, tuple(demos[k] for k in train), demos[val], demos[test], truths[test]))
    return splits


def task_splits(task, n_train=None, repeats=N_REPEATS, seed=0):
    """
    Synthetic splits of ``task`` (one of :data:`TASKS`), fresh scenes for every split.

    Split i is drawn from the i-th child of ``numpy.random.SeedSequence(seed)``.
    pick_place: :func:`~.synthetic.extrapolation_split_with_truth` with n_train
    + 1 demos with both objects on the right half of the table (the last one
    is the validation demo) and a test scene with an object well inside the
    left half.  pouring, shooting, sweeping: :func:`~.synthetic_tasks.task_split`
    (n_train None: the task's default) and one more demo of the task as the
    validation demo.  The test demo is scored against its noise-free truth.
    """
    if task not in TASKS:
        raise EvaluationError(f'task must be one of {list(TASKS)}, got {task!r}')
    if n_train is not None and n_train < 2:
        raise EvaluationError(f'n_train must be at least 2, got {n_train}')
    _check_repeats(repeats)
    splits = []
    for i, child in enumerate(np.random.SeedSequence(seed).spawn(repeats)):
        rng = np.random.default_rng(child)
        if task == PICK_PLACE:
            n = N_TRAIN if n_train is None else n_train
            train, test, truth = extrapolation_split_with_truth(rng, n + 1)
            train, validation = train[:n], train[n]
        else:
            train, test, truth, _, _ = task_split(task, rng, n_train)
            validation = task_with_truth(task, 1, rng)[0].demo
        splits.append(Split(i, tuple(train), replace(validation, name='validation'), test, truth))
    return splits


def _check_repeats(repeats):
    if int(repeats) < 1:
        raise EvaluationError(f'repeats must be at least 1, got {repeats}')


# -- methods --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Method:
    """
    A method under evaluation: ``fit(train, validation) -> model``.

    The model has ``predict(frame_poses, phases) -> (mean (T, D), cov (T, D, D) or None)``,
    or, if ``multimodal``, ``predict_modes(frame_poses, phases) -> [mode, ...]``
    with ``mode.weight``, ``mode.mean`` (T, D) and ``mode.cov``.
    """

    key: str
    label: str
    fit: Callable
    multimodal: bool = False


def standard_methods(basis=None, learner='em', endpoints=Endpoints(), via_std=VIA_STD,
                     gmm_candidates=COMPONENT_CANDIDATES, paired_frames=False, n_modes=2,
                     frames=None):
    """
    Return the paper's comparison: key -> :class:`Method`, in table order.

    tp-promp: TPProMP.fit with the frame set ``frames`` ('objects' by default,
    'selected' with ``paired_frames``).  tp-promp-auto: TPProMP.fit_auto, frame
    set and n_rbf chosen by leave-one-demo-out error on the training demos alone
    (the demos as given, as every method gets them; ``basis`` gives only its
    polynomial order).  tp-promp-gmm: TPProMP.fit with a mixture of ``n_modes``
    ProMPs, scored per mode (multi-modal).  promp: TPProMP.fit_global
    conditioned on start and end via-points (std ``via_std`` m) placed by
    ``endpoints`` (default: the mean training offsets, world axes, from the
    first / last object).  tp-gmm: time-based TP-GMM, components chosen on the
    validation demo among ``gmm_candidates``.  dmp: a DMP of the mean demo
    between the same start and end points.
    """
    fit = dict(learner=learner, paired_frames=paired_frames, frames=frames)
    return {
        m.key: m
        for m in (
            Method('tp-promp', 'TP-ProMP', lambda train, val: TPProMP.fit(train, basis, **fit)),
            Method(
                'tp-promp-auto', 'TP-ProMP auto (LOO)', lambda train, val: fit_auto(
                    TPProMP, train, learner=learner, poly_order=(basis or Basis()).poly_order)[0]),
            Method('tp-promp-gmm', f'TP-ProMP mixture ({n_modes} modes)', lambda train, val:
                   TPProMP.fit(train, basis, n_components=n_modes, **fit), multimodal=True),
            Method(
                'promp', 'ProMP + start/end', lambda train, val: ConditionedGlobalProMP.fit(
                    train, endpoints, via_std, basis, learner)),
            Method('tp-gmm', 'TP-GMM (time-based)',
                   lambda train, val: TPGMM.fit_selected(train, val, gmm_candidates)),
            Method('dmp', 'DMP', lambda train, val: SceneDMP.fit(train, endpoints)),
        )
    }


# -- scoring --------------------------------------------------------------------------------------
def check_n_phases(n_phases):
    """Return an odd number >= 3 of phases, so that 0, 0.5 and 1 are among them."""
    n = int(n_phases)
    if n < 3 or n % 2 == 0:
        raise EvaluationError(
            f'n_phases must be odd and >= 3 (so phase 0.5 is sampled), got {n_phases}')
    return n


@dataclass(frozen=True)
class Column:
    """An error column: its name, the table unit and the factor from the array unit to it."""

    name: str
    unit: str
    scale: float
    digits: int


def error_columns(dim):
    """
    Position distances (m, shown in mm) at :data:`POINTS`.

    For 7-D states also quaternion distances there.
    """
    columns = [Column(p, 'mm', 1e3, 1) for p in POINTS]
    if dim == 7:
        columns += [Column(f'q {p}', 'qdist', 1.0, 3) for p in POINTS]
    return columns


def trajectory_errors(mean, truth):
    """
    Errors of a predicted mean (T, D) against the truth (T, D) at T (odd) phases.

    In :func:`error_columns` order.

    Positions: Euclidean distance (m).  Quaternions (7-D): min(|q1 - q2|, |q1 + q2|)
    (:func:`~.metrics.quaternion_distance`, sign-invariant, in [0, sqrt 2]).
    Each at the first, middle and last phase and averaged over all phases.
    """
    mean, truth = np.asarray(mean, dtype=float), np.asarray(truth, dtype=float)
    if mean.shape != truth.shape:
        raise EvaluationError(
            f'predicted mean {mean.shape} and truth {truth.shape} differ in shape')
    parts = [position_distance(mean[:, :3], truth[:, :3])]
    if truth.shape[1] == 7:
        parts.append(quaternion_distance(mean[:, 3:], truth[:, 3:]))
    return np.concatenate([[d[0], d[len(d) // 2], d[-1], d.mean()] for d in parts])


@dataclass
class Row:
    """
    One table row: a method (and, for multi-modal methods, a scoring rule) over all splits.

    errors (repeats, columns) in :func:`error_columns` order, metres and quaternion
    distances; fit_s and predict_s (repeats,) seconds.
    """

    label: str
    errors: np.ndarray
    fit_s: np.ndarray
    predict_s: np.ndarray

    def summary(self):
        """Mean and SD (ddof 1; 0 for one repeat) of each error column: two arrays (columns,)."""
        sd = self.errors.std(axis=0, ddof=1) if len(self.errors) > 1 else np.zeros(
            self.errors.shape[1])
        return self.errors.mean(axis=0), sd


@dataclass
class Evaluation:
    """
    The protocol's result.

    Rows in method order, and every method's prediction on the first split.
    """

    rows: list
    n_phases: int
    dim: int
    example_split: Split
    example_predictions: dict = field(
        default_factory=dict)  # label -> mean (T, D) on example_split

    @property
    def n_repeats(self):
        return len(self.rows[0].errors)

    @property
    def columns(self):
        return error_columns(self.dim)

    def row(self, label):
        for r in self.rows:
            if r.label == label:
                return r
        raise KeyError(f'no row {label!r}; rows are {[r.label for r in self.rows]}')


def _check_split(split):
    """Check the test demo is neither a training nor the validation demo (identity and name)."""
    used = list(split.train) + [split.validation]
    if any(d is split.test or d.name == split.test.name for d in used):
        raise EvaluationError(
            f'split {split.index}: the test demo {split.test.name!r} is also a training or '
            f'validation demo')


def _labels(method):
    """Return the row labels of ``method``: its label, or one per mode rule for a mixture."""
    if method.multimodal:
        return [f'{method.label} [{RULE_CLOSEST}]', f'{method.label} [{RULE_TOP}]']
    return [method.label]


def _fit_predict(method, split, phases):
    """Fit ``method`` on ``split``, predict its test scene: (prediction, fit s, predict s)."""
    try:
        t0 = time.perf_counter()
        model = method.fit(list(split.train), split.validation)
        t1 = time.perf_counter()
        if method.multimodal:
            prediction = list(model.predict_modes(split.test.frames, phases))
        else:
            prediction = model.predict(split.test.frames, phases)[0]
        t2 = time.perf_counter()
    except TPProMPError as e:
        raise EvaluationError(f'{method.label} failed on split {split.index}: {e}') from None
    return prediction, t1 - t0, t2 - t1


def _scored(method, prediction, truth, split):
    """
    Return label -> (errors, predicted mean) of one method's prediction on one split.

    A mixture's modes are scored twice: the mode closest to the truth on average and the
    mode of largest weight.
    """
    if not method.multimodal:
        return {method.label: (trajectory_errors(prediction, truth), prediction)}
    modes = prediction
    if not modes:
        raise EvaluationError(f'{method.label} predicted no modes on split {split.index}')
    per_mode = [trajectory_errors(mode.mean, truth) for mode in modes]
    # by the average position error (for 7-D states the quaternion columns follow it)
    closest = int(np.argmin([e[POINTS.index('average')] for e in per_mode]))
    top = int(np.argmax([mode.weight for mode in modes]))
    label_closest, label_top = _labels(method)
    return {label_closest: (per_mode[closest], modes[closest].mean),
            label_top: (per_mode[top], modes[top].mean)}


def evaluate(splits, methods, n_phases=N_PHASES, progress=None):
    """
    Run every method on every split; returns an :class:`Evaluation`.

    methods: iterable of :class:`Method`.  progress: optional callable
    (splits done, total) after each split.  A method raising a TPProMPError on
    a split stops the evaluation with an EvaluationError naming both.
    """
    splits, methods = list(splits), list(methods)
    if not splits or not methods:
        raise EvaluationError(
            f'need at least one split and one method, got {len(splits)} and {len(methods)}')
    phases = np.linspace(0.0, 1.0, check_n_phases(n_phases))
    labels = [lab for m in methods for lab in _labels(m)]
    if len(set(labels)) != len(labels):
        raise EvaluationError(f'method labels are not unique: {labels}')
    errors = {lab: [] for lab in labels}
    times = {m.label: ([], []) for m in methods}
    example = {}
    for n, split in enumerate(splits):
        _check_split(split)
        truth = states_at(split.truth, phases)
        for m in methods:
            prediction, fit_s, predict_s = _fit_predict(m, split, phases)
            times[m.label][0].append(fit_s)
            times[m.label][1].append(predict_s)
            for lab, (err, mean) in _scored(m, prediction, truth, split).items():
                errors[lab].append(err)
                if n == 0:
                    example[lab] = mean
        if progress is not None:
            progress(n + 1, len(splits))
    return Evaluation(_rows(methods, errors, times), len(phases), splits[0].truth.dim, splits[0],
                      example)


def _rows(methods, errors, times):
    """Return the table rows in method order: errors per label, fit and predict s per method."""
    rows = []
    for m in methods:
        fit_s, predict_s = (np.array(t) for t in times[m.label])
        rows += [Row(lab, np.array(errors[lab]), fit_s, predict_s) for lab in _labels(m)]
    return rows


# -- tables ---------------------------------------------------------------------------------------
def format_markdown(evaluation, timing=True):
    """
    Return the table as markdown lines.

    Mean +/- SD per error column, then mean fit / predict time in ms.
    """
    head = (['method'] + [f'{c.name} [{c.unit}]' for c in evaluation.columns]
            + (['fit [ms]', 'predict [ms]'] if timing else []))
    lines = ['| ' + ' | '.join(head) + ' |', '|---' + '|---:' * (len(head) - 1) + '|']
    for r in evaluation.rows:
        mean, sd = r.summary()
        cells = [f'{c.scale * m:.{c.digits}f} +/- {c.scale * s:.{c.digits}f}'
                 for c, m, s in zip(evaluation.columns, mean, sd)]
        if timing:
            cells += [f'{1e3 * r.fit_s.mean():.1f}', f'{1e3 * r.predict_s.mean():.1f}']
        lines.append(f'| {r.label} | ' + ' | '.join(cells) + ' |')
    return lines


def format_csv(evaluation, timing=True):
    """
    Return the table as CSV text.

    Mean and SD of each error column in its table unit, then fit / predict ms.
    """
    out = io.StringIO()
    w = csv.writer(out, lineterminator='\n')
    w.writerow(['method', 'repeats'] + [
        f'{c.name.replace(" ", "_")}_{s}_{c.unit}' for c in evaluation.columns
        for s in ('mean', 'sd')
    ] + (['fit_ms', 'predict_ms'] if timing else []))
    for r in evaluation.rows:
        mean, sd = r.summary()
        cells = [
            f'{c.scale * v:.{c.digits + 2}f}' for c, pair in zip(evaluation.columns, zip(mean, sd))
            for v in pair
        ]
        if timing:
            cells += [f'{1e3 * r.fit_s.mean():.3f}', f'{1e3 * r.predict_s.mean():.3f}']
        w.writerow([r.label, len(r.errors)] + cells)
    return out.getvalue()
