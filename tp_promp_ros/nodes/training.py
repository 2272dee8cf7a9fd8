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
Bags -> demos -> TP-ProMP -> model file: the learner's work, without rclpy.

``learner_node`` is a ROS shell around :func:`train`; this module imports only
the core and :mod:`msg_adapters.bags` (rosbags), so training from bags also
works in a process that never imports rclpy or a ROS message package.

With ``preprocess`` each bag is read as a raw recording and the core's
preprocessing :class:`~tp_promp_ros.core.preprocess.Pipeline` makes the
training set (cropping to the motion or splitting at rests, resampling, 3-sigma
outlier removal, alignment); its report is logged and saved in the model's
training summary.  Without it each bag is one demo as recorded.

Whatever happens to a demo is said: repeated stamps merged (counted per
demo), bags skipped, demos dropped, repaired (glitch samples) or cropped in
preprocessing (one warning each, :meth:`TrainingReport.warnings`), and demos that all
last the same, whose durations cannot tell an observed motion's speed, and mixture components
of fewer than 2 demos, which learn their spread from the prior; the summary
says 'trained on N of M
demos given'.  With fewer than ``min_demos`` left no model is written, nor when some of the
demos given were lost (skipped, dropped) and the model file holds a model trained on more
(:func:`_worse_fed`); a model file whose folder cannot be written is refused before any bag
is read.

With ``auto`` (the default) the frame set, the basis size and -- with
``preprocess``, unless recordings are split -- cropping and DTW alignment on
or off are chosen by leave-one-demo-out error on the bags' own demos
(:mod:`tp_promp_ros.core.auto`); the candidate table goes to the log and to
the model's training summary under 'auto'.

With ``calibrate_observation`` (the default) the trust the predictor gives an observed motion
(``observed_topic``, eq. O3 of :mod:`tp_promp_ros.core.observe`) is chosen by
leave-one-demo-out: each demo the model was fit on observed by a model fit on the others with
the same settings.  A calibration that fails leaves the model uncalibrated, never unwritten.
"""

from dataclasses import dataclass, field
import os
from pathlib import Path
from typing import List, Tuple

from msg_adapters.bags import find_bags, read_demo_bag, read_raw_bag
from msg_adapters.logtext import printable
import numpy as np
from tp_promp_ros.core import auto as auto_select
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.demos import Demo, STAMP_TOLERANCE
from tp_promp_ros.core.errors import ModelFileError, TPProMPError
from tp_promp_ros.core.limits import weight_dimension_problem
from tp_promp_ros.core.mixture import DEMOS_PER_COMPONENT
from tp_promp_ros.core.model_file import load_model, save_model
from tp_promp_ros.core.observe import (calibrate_observation, calibrated_trust, MIN_LOG_SPREAD,
                                       TRUST_KEY)
from tp_promp_ros.core.preprocess import PAPER_DT, Pipeline, PreprocessError, Report, Segmentation
from tp_promp_ros.core.tppromp import TPProMP

from .parameters import first_reason, LEARNER

#: Most samples of a demo fit as recorded (preprocess false, or auto's candidates without
#: preprocessing): its held-out error predicts at each of its samples, 8.7 kB each with 4 frames
#: (20000: fit 2.8 s, prediction 1.5 s, 235 MB; 1e6 would take 9 GB).
MAX_RECORDED_SAMPLES = 20_000


class TrainingError(TPProMPError):
    """Training did not produce a model; the message lists every skipped bag and why."""


@dataclass(frozen=True)
class TrainingConfig:
    """
    What to read and how to fit: the learner's parameters of the same name.

    bag_path is one bag or a directory whose subdirectories are bags (one
    recording each), model_path the model file to write (atomically;
    untouched when training fails), object_topics object name -> PoseStamped
    topic (order = the model's object order).  The unit, range and meaning
    of every other field is in :data:`tp_promp_ros.nodes.parameters.LEARNER`,
    the one table the learner node, the CLI and :meth:`check` read.
    """

    bag_path: str
    model_path: str
    gripper_topic: str = '/gripper/pose'
    object_topics: dict = field(
        default_factory=lambda: {'object_a': '/object_a/pose', 'object_b': '/object_b/pose'}
    )
    motion_threshold: float = 0.01
    sample_rate: float = 0.0
    n_rbf: int = 21
    rbf_width: float = 0.0
    poly_order: int = 3
    learner: str = 'em'
    orientation: bool = False
    n_components: int = 1
    paired_frames: bool = False
    frames: str = 'objects'
    auto: bool = True
    auto_margin: float = auto_select.MARGIN
    calibrate_observation: bool = True
    preprocess: bool = True
    split_recordings: bool = False
    resample_dt: float = PAPER_DT
    alignment: str = 'dtw'
    outlier_sigma: float = 3.0
    speed_threshold: float = Segmentation.threshold
    min_demos: int = 4
    max_demos: int = 60
    training_workers: int = 0
    outlier_min_set: int = 8
    outlier_max_fraction: float = 0.25

    def check(self) -> None:
        """Raise TrainingError naming the first bad option."""
        if not self.bag_path:
            raise TrainingError('bag_path is empty: give a bag or a directory of bags')
        if not self.model_path:
            raise TrainingError('model_path is empty: give the model file to write')
        if not self.gripper_topic:
            raise TrainingError('gripper_topic is empty')
        if not self.object_topics:
            raise TrainingError('no object frames: give at least one frame name -> pose topic')
        empty = [f for f, t in self.object_topics.items() if not t]
        if empty:
            raise TrainingError(f'object topic of frame(s) {empty} is empty')
        if self.split_recordings and not self.preprocess:
            raise TrainingError(
                "split_recordings needs preprocess: the split is the pipeline's segmentation"
            )
        reason = first_reason(
            LEARNER, {name: getattr(self, name) for name in LEARNER if hasattr(self, name)}
        )
        if reason:
            raise TrainingError(reason)
        if self.min_demos > self.max_demos:
            raise TrainingError(
                f'min_demos {self.min_demos} exceeds max_demos {self.max_demos}: no number of '
                'demos could train'
            )
        frames = len(self.object_topics) ** (2 if self.frame_set() == 'all' else 1)
        problem = weight_dimension_problem(
            7 if self.orientation else 3,
            frames,
            self.basis().n_features,
            self.n_components or 1,  # 0: TPProMP.fit checks the most components it may choose
        )
        if problem:
            raise TrainingError(
                f'model too large: {problem}, from n_rbf {self.n_rbf}, poly_order '
                f'{self.poly_order}, frames {self.frame_set()!r} over {len(self.object_topics)} '
                f'object(s){", orientation" if self.orientation else ""}; lower n_rbf'
            )

    def frame_set(self) -> str:
        """
        Return frames (checked by :meth:`check`), or 'selected' with paired_frames (older name).

        Raises TrainingError when the two disagree.
        """
        if self.paired_frames and self.frames not in ('objects', 'selected'):
            raise TrainingError(
                f"paired_frames is frames 'selected', but frames is {self.frames!r}: "
                'set one of them'
            )
        return 'selected' if self.paired_frames else self.frames

    def basis(self) -> Basis:
        return Basis(n_rbf=self.n_rbf, width=self.rbf_width or None, poly_order=self.poly_order)

    def pipeline(self) -> Pipeline:
        return Pipeline(
            split=self.split_recordings,
            dt=self.resample_dt,
            n_sigma=self.outlier_sigma or None,
            alignment=self.alignment,
            segmentation=Segmentation(self.speed_threshold, 0.5 * self.speed_threshold),
            outlier_min_set=self.outlier_min_set,
            outlier_max_fraction=self.outlier_max_fraction,
            min_demos=self.min_demos,
        )


@dataclass(frozen=True)
class TrainingReport:
    """
    Describe a successful training.

    The model, where it was written, which demos were used, which bags skipped, the preprocessing
    report (None without preprocessing), how many demos were given (bags found, or with
    split_recordings the pieces found), the samples merged for repeated stamps per recording and
    notes worth a warning.
    """

    model: TPProMP
    model_path: str
    demos: tuple
    skipped: tuple  # (bag name, reason) pairs
    preprocessing: Report = None
    given: int = 0
    merged: dict = field(default_factory=dict)
    notes: tuple = ()

    def warnings(self) -> List[str]:
        """
        Return the notes, then one line per demo dropped, repaired or cropped.

        Repairs name their glitch samples; every line gives the numbers.
        """
        rows = self.preprocessing.rows if self.preprocessing else []
        out = list(self.notes) + [
            f'dropped {r.name!r} at {r.stage}: {r.reason}' for r in rows if not r.kept
        ]
        repaired = {
            r.source: r.repairs for r in rows if r.repairs
        }  # pieces of a split recording share it
        out += [
            f'repaired {len(g)} glitch sample(s) of {source!r}: '
            + ', '.join(
                f'sample {x.sample} (t = {x.time:.2f} s) moved {1000 * x.moved:.0f} mm' for x in g
            )
            for source, g in repaired.items()
        ]
        out += [
            f'cropped {r.name!r} to its motion: {r.raw_duration:.2f} s recorded, '
            f'{r.motion_duration:.2f} s kept '
            f'(rests of {r.cut_start:.2f} s cut at the start, {r.cut_end:.2f} s at the end)'
            for r in rows
            if r.kept and r.name == r.source and r.cut_start + r.cut_end > 0
        ]
        return out

    def validation(self) -> List[str]:
        """Return the auto candidate table and the choice as text lines; none without auto."""
        table = self.model.summary.get('auto')
        return auto_select.describe(table) if table else []

    def describe(self) -> str:
        m = self.model
        text = (
            f'trained on {len(self.demos)} of {self.given} demos given {list(self.demos)} -> '
            f'{printable(self.model_path)} '
            f'({m.dim}-D, {m.n_components} component(s), frames {list(m.frame_names)})'
        )
        chosen = self.model.summary.get('auto', {}).get('chosen')
        if chosen:
            text += (
                f'; chosen by leave-one-demo-out: preprocessing {chosen["preprocessing"]}, frames '
                f'{chosen["frames"]}, n_rbf {chosen["n_rbf"]} ({1e3 * chosen["error_m"]:.1f} mm)'
            )
        if TRUST_KEY in m.summary:
            trust, table = calibrated_trust(m, 0.0), m.summary[TRUST_KEY]
            text += (f'; observation trust by leave-one-demo-out ({table["seconds"]:.1f} s): '
                     f'{"not conditioned" if trust is None else trust.label()}, duration rate '
                     f'{table["duration_rate"]:g}')
        if self.skipped:
            text += f'; skipped {len(self.skipped)}: ' + '; '.join(
                reason for _, reason in self.skipped
            )
        removed = [r for r in self.preprocessing.rows if not r.kept] if self.preprocessing else []
        if removed:
            text += f'; removed {len(removed)} in preprocessing: ' + '; '.join(
                f'{r.name!r} at {r.stage}: {r.reason}' for r in removed
            )
        return text


def load_demos(config: TrainingConfig) -> Tuple[list, list]:
    """
    Read every bag: (recordings, skipped).

    One recording per readable bag, a :class:`RawDemo` with ``preprocess``,
    else a :class:`Demo`; skipped lists (bag name, reason) for the others.
    """
    read = read_raw_bag if config.preprocess else read_demo_bag
    recordings, skipped = [], []
    try:
        bags = find_bags(config.bag_path)
    except TPProMPError as exc:
        raise TrainingError(str(exc)) from None
    for bag in bags:
        try:
            recordings.append(
                read(
                    bag,
                    config.gripper_topic,
                    config.object_topics,
                    config.motion_threshold,
                    config.orientation,
                    config.sample_rate,
                )
            )
        except TPProMPError as exc:
            skipped.append((bag.name, str(exc)))
    return recordings, skipped


def _too_long(demo):
    return (
        f'bag {demo.name!r}: {len(demo.times)} samples, more than MAX_RECORDED_SAMPLES = '
        f'{MAX_RECORDED_SAMPLES} for a demo fit as recorded (preprocess false, or auto); '
        'record at a lower rate, or resample it (preprocess true, auto false)'
    )


def _preprocessed(config, demos, skipped, untouched, reasons):
    """
    Run the preprocessing pipeline: (demos, report, given).

    Raises TrainingError when too few demos remain.
    """
    try:
        result = config.pipeline().run(demos)
    except PreprocessError as exc:
        rows = exc.report.rows
        raise TrainingError(
            f'preprocessing kept {len(exc.report.kept)} of {len(rows)} demo(s), need '
            f'at least {config.min_demos} (min_demos); {untouched}{reasons}\n'
            f'{exc.report.format()}'
        ) from None
    return result.demos, result.report, len(result.report.rows) + len(skipped)


def usable_cores():
    """Return the number of cores this process may run on (all of the machine's off Linux)."""
    if hasattr(os, 'sched_getaffinity'):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _auto_needs(config):
    """Return the fewest demos auto validates on (a fold leaves one out; C modes need 2 C)."""
    return max(auto_select.MIN_DEMOS, DEMOS_PER_COMPONENT * config.n_components + 1)


def _fit(config, demos, vary, progress, notes):
    """
    Fit: (model, the auto choice's preprocessing report or None, the demos it was fit on).

    By leave-one-demo-out with auto (3 or more demos), else as set.
    """
    fit_options = {'learner': config.learner, 'n_components': config.n_components or None}
    need = _auto_needs(config)
    if config.auto and len(demos) >= need:
        pipelines = auto_select.preprocessing_variants(config.pipeline()) if vary else None
        if vary:
            demos = [Demo(d.times, d.states, d.objects, d.name, d.merged) for d in demos]
        model, report = auto_select.fit_auto(
            TPProMP,
            demos,
            pipelines=pipelines,
            poly_order=config.poly_order,
            progress=progress and auto_select.ProgressLines(progress),
            margin=config.auto_margin,
            workers=config.training_workers or usable_cores(),
            **fit_options,
        )
        if vary:  # the chosen preprocessing's demos, as fit_auto made them
            label = model.summary['auto']['chosen']['preprocessing']
            demos = auto_select.preprocess(pipelines[label], demos)[0]
        return model, report, demos
    if config.auto:
        modes = (f' of a {config.n_components}-component mixture ({DEMOS_PER_COMPONENT} per '
                 'component in every fold)' if need > auto_select.MIN_DEMOS else '')
        notes.append(
            f'auto: leave-one-demo-out{modes} needs at least {need} demos, got '
            f'{len(demos)}; trained with frames {config.frame_set()!r}, n_rbf {config.n_rbf}'
        )
    model = TPProMP.fit(demos, basis=config.basis(), frames=config.frame_set(), **fit_options)
    return model, None, demos


def _calibrated(config, model, demos, notes):
    """
    Return ``model`` with the trust in an observed motion chosen on its demos (eq. O3).

    Each of ``demos`` (those the model was fit on) is held out and observed by a model fit on
    the others with ``model``'s basis, frame set, components and learner.  Without
    calibrate_observation: ``model``; when it cannot be calibrated (fewer than 3 demos, a fit
    or a factorisation fails): ``model`` and a note saying why, the training a success.
    """
    if not config.calibrate_observation:
        return model

    def fit(train):
        return TPProMP.fit(train, basis=model.basis, frames=model.frame_set,
                           n_components=model.n_components, learner=config.learner, up=model.up)

    try:
        return calibrate_observation(model, demos, fit)
    except (TPProMPError, ValueError, ArithmeticError) as exc:  # LinAlgError is a ValueError
        notes.append(f'observation trust not calibrated ({exc}): the predictor trusts an '
                     'observed motion as an uncalibrated model (README: Following an observed '
                     'motion)')
        return model


def _equal_durations(model, merged):
    """
    Return a note when every demo lasts the same (to 1 ms), else none.

    Their durations then say nothing of how fast a motion goes, and the duration prior of an
    observed motion (eq. O1) is the one duration with its floor spread alone.  Recordings a
    time-aligning export wrote all last the reference's duration (their repeated stamps say
    so); recordings cut to one length too.
    """
    durations = model.summary.get('durations_s') or []
    if len(durations) < auto_select.MIN_DEMOS or max(durations) - min(durations) > STAMP_TOLERANCE:
        return []
    cause = (f' ({sum(merged.values())} repeated stamps merged: as a time-aligning export '
             "writes recordings, all on its reference's duration)" if merged else '')
    return [f'all {len(durations)} demos last {durations[0]:.3f} s{cause}: their durations say '
            'nothing of how fast a motion goes, so an observed motion (observed_topic) is '
            f'placed in phase by {durations[0]:.3f} s +- {100 * MIN_LOG_SPREAD:.0f} % alone, and '
            'a faster or slower one at the wrong phase; if the tracker sampled at a fixed '
            'rate, sample_rate set to it puts each sample at its own instant']


def _unsettled(model):
    """
    Return a note per component whose EM stopped at its iteration limit, not settled.

    Such a fit may be far off (demos shorter than the basis has functions: the ridge fit starts
    it with no noise, and the weights wander); nothing else would say so.
    """
    return [f'the EM fit{f" of component {c}" if model.n_components > 1 else ""} stopped after '
            f'{s["n_iter"]} iterations, not settled: the model may be unreliable; fewer RBFs '
            '(n_rbf) or more or longer demos help'
            for c, s in enumerate(p.summary for p in model.components)
            if s.get('converged') is False]


def _thin_components(model):
    """
    Return a note per mixture component that holds fewer than DEMOS_PER_COMPONENT demos.

    A component's demos are those it is the most probable for (``train_labels``).  The
    clustering keeps 2 a group where the demos allow it, else a component learns its spread
    from one demo and the prior; nothing else would say so (the model has its components).
    """
    if model.n_components == 1:
        return []
    counts = np.bincount(model.train_labels, minlength=model.n_components)
    return [f'mixture component {c} holds {n} of the {counts.sum()} demos (weight '
            f'{model.mixture_weights[c]:.2f}), fewer than the {DEMOS_PER_COMPONENT} a component '
            'learns its spread from: fewer components (n_components) or more demos of each mode '
            'help' for c, n in enumerate(counts.tolist()) if n < DEMOS_PER_COMPONENT]


def _summarize(model, report, given, merged):
    """Write the preprocessing report, demo counts and merged samples into the model summary."""
    if report is not None:
        model.summary['preprocessing'] = {
            'alignment': report.method,
            'dt_s': report.dt,
            'reference': report.reference,
            'outlier_rounds': report.outlier_rounds,
            'notes': list(report.notes),
            'demos': report.as_dicts(),
        }
    model.summary.update(
        demos_given=given,
        merged_samples=merged,
        training=f'trained on {len(model.summary["demos"])} of {given} demos given',
    )


def train(config: TrainingConfig, progress=None) -> 'TrainingReport':
    """
    Read the bags, preprocess (if asked), fit, and save the model atomically.

    With preprocessing the model's training summary gets the pipeline's
    report under 'preprocessing', and 'training': 'trained on N of M demos
    given'; with ``auto`` the candidate table under 'auto', and ``progress``
    (a callable taking a line of text) hears how the validation goes.  Raises
    :class:`TrainingError` (bad option, fewer than 2 usable demos or fewer
    than ``min_demos`` left, a fit failure, running out of memory, a model the
    loader would refuse) and leaves any existing model file untouched.
    """
    config.check()
    try:
        return _train(config, progress)
    except MemoryError:
        raise TrainingError(
            'ran out of memory (MemoryError) reading, preprocessing or fitting the demos in '
            f'{printable(config.bag_path)}: lower n_rbf, raise resample_dt or train on fewer '
            f'or shorter recordings; model file {printable(config.model_path)} left untouched'
        ) from None


def _writable_folder(model_path):
    """Make the model file's folder; TrainingError unless a file can be written in it."""
    try:
        folder = Path(model_path).resolve().parent
    except (OSError, RuntimeError) as exc:  # RuntimeError: a symlink loop
        raise TrainingError(f'model_path {printable(model_path)}: cannot resolve it '
                            f'({printable(exc)}); nothing trained') from None
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TrainingError(f'model_path {printable(model_path)}: cannot make its folder '
                            f'({exc.strerror}); nothing trained') from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise TrainingError(f'model_path {printable(model_path)}: its folder is not writable; '
                            'nothing trained')


def _worse_fed(path, model, given):
    """
    Return why the model at ``path`` must not be replaced by ``model``, or None.

    It must not when ``model`` left out some of the ``given`` demos (bags skipped, demos
    dropped: said above) and the model there was trained on more demos than ``model``: a
    training that lost demos does not replace a better-fed model.  A file that is no model
    may be replaced.
    """
    trained = len(model.summary['demos'])
    if trained >= given or not os.path.isfile(path):
        return None
    try:
        had = len(load_model(path, TPProMP).summary.get('demos') or ())
    except (ModelFileError, OSError):
        return None
    if had <= trained:
        return None
    return (f'not replacing the model in {printable(path)}, trained on {had} demos, with one '
            f'trained on {trained} of the {given} demos given ({given - trained} skipped or '
            'dropped: fix or remove those bags, or remove the model file to replace it)')


def _train(config, progress):
    """Return the :func:`train` report of a checked config."""
    _writable_folder(config.model_path)
    demos, skipped = load_demos(config)
    if not config.preprocess or (config.auto and not config.split_recordings):
        skipped += [(d.name, _too_long(d)) for d in demos if len(d.times) > MAX_RECORDED_SAMPLES]
        demos = [d for d in demos if len(d.times) <= MAX_RECORDED_SAMPLES]
    merged = {d.name: d.merged for d in demos if d.merged}
    given = len(demos) + len(skipped)
    untouched = f'model file {printable(config.model_path)} left untouched'
    reasons = ''.join(f'\n  {reason}' for _, reason in skipped)
    if len(demos) > config.max_demos:
        raise TrainingError(
            f'{len(demos)} demos in {printable(config.bag_path)}, more than max_demos '
            f'{config.max_demos}: training refused (with auto every candidate is validated on '
            'all of them); raise max_demos or train on fewer recordings; '
            f'{untouched}'
        )
    need = 1 if config.split_recordings else 2  # one recording can hold several demos
    if len(demos) < need:
        raise TrainingError(
            f'{len(demos)} usable demo(s) in {printable(config.bag_path)}, need at least {need}; '
            f'{untouched}{reasons}'
        )
    report, notes = None, []
    # with auto, preprocessing on or off is one more choice, made on the recordings as given
    vary = (
        config.auto
        and config.preprocess
        and not config.split_recordings
        and len(demos) >= _auto_needs(config)
    )
    if config.preprocess and not vary:
        demos, report, given = _preprocessed(config, demos, skipped, untouched, reasons)
    if len(demos) < config.min_demos:
        raise TrainingError(
            f'{len(demos)} of {given} demos given remain, need at least {config.min_demos} '
            f'(min_demos); {untouched}{reasons}'
        )
    try:
        model, chosen, fitted = _fit(config, demos, vary, progress, notes)
    except TPProMPError as exc:
        raise TrainingError(
            f'fit failed on {len(demos)} demos: {exc}; {untouched}{reasons}'
        ) from None
    report = chosen if vary else report
    model = _calibrated(config, model, fitted, notes)
    notes += _equal_durations(model, merged) + _unsettled(model) + _thin_components(model)
    _summarize(model, report, given, merged)
    path = str(Path(config.model_path).resolve())
    worse = _worse_fed(path, model, given)
    if worse:
        raise TrainingError(f'{worse}; {untouched}{reasons}')
    try:
        save_model(model, path)
    except ModelFileError as exc:
        raise TrainingError(f'{exc}; {untouched}') from None
    except OSError as exc:
        raise TrainingError(f'cannot write the model file {printable(path)}: {exc.strerror}; '
                            f'{untouched}') from None
    return TrainingReport(
        model,
        path,
        tuple(model.summary['demos']),
        tuple(skipped),
        report,
        given,
        merged,
        tuple(notes),
    )
