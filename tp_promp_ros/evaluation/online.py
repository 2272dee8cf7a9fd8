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
Online prediction against the static one (``tp-promp evaluate --observe``, issue 21).

On every split a TP-ProMP method is fit on the training demos and its observation trust
calibrated on them (:func:`~tp_promp_ros.core.observe.calibrate_observation`); then, for each
observed fraction f, the test demo's samples at phase <= f (its own times from its start, its
recorded or noisy states) are handed to ``model.observe`` with the duration unknown.  Scored
against the test demo's truth at ``n_phases`` phases:

- rest: the mean position error over the phases after f, of the observed model and of the
  static prediction (the object poses alone);
- end: the position error at phase 1, both;
- phase: |estimated - true phase| of the last observed sample;
- mode (mixtures): whether the most probable mode, static and after the observation, is the
  mode closest to the truth (by the static modes' mean error over all phases).

Ratios are of the means over the splits.  Units: metres in the arrays, mm in the tables.
"""

from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
import multiprocessing
import os
import threading

import numpy as np
from tp_promp_ros.core.demos import states_at
from tp_promp_ros.core.observe import calibrate_observation
from tp_promp_ros.core.observe import errors_after
from tp_promp_ros.core.observe import nearest_mode
from tp_promp_ros.core.observe import observed_part

from .protocol import check_n_phases
from .protocol import EvaluationError
from .protocol import N_PHASES

#: Observed fractions of ``tp-promp evaluate --observe`` by default.
OBSERVED_FRACTIONS = (0.1, 0.3, 0.5)
#: The work of :func:`evaluate_online` for its forked workers: (splits, methods, fractions,
#: phases, calibrate), set before they fork (the methods' fits are closures, not picklable).
_work: tuple | None = None


def usable_cpus() -> int:
    """Return the CPUs this process may run on."""
    if hasattr(os, 'sched_getaffinity'):  # Linux: the CPUs it may use, not the machine's
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


@dataclass
class OnlineRow:
    """
    One method at one observed fraction, over the splits.

    rest, end: (splits, 2) errors (m), static then observed; phase_error (splits,); right_mode
    (splits, 2) bool, static then observed, or None for a single-mode model; trust: the trust
    each split used (its label).
    """

    label: str
    fraction: float
    rest: np.ndarray
    end: np.ndarray
    phase_error: np.ndarray
    right_mode: np.ndarray | None
    trust: list

    def ratios(self):
        """Return the observed / static ratio of the mean rest and mean end errors."""
        rest, end = self.rest.mean(axis=0), self.end.mean(axis=0)
        return rest[1] / rest[0], end[1] / end[0]


def observe_split(model, split, fractions, phases):
    """
    Return per fraction (rest (2,), end (2,), phase error, right mode or None, trust label).

    ``model`` is fit (and calibrated) on ``split.train``.
    """
    test = split.test
    truth = states_at(split.truth, phases)
    static = model.predict(test.frames, phases)[0]
    closest = (nearest_mode(model, test.frames, phases, truth)
               if model.n_components > 1 else None)
    out = []
    for fraction in fractions:
        times, states = observed_part(test, fraction)
        seen = model.observe(test.frames, times, states)
        mean = seen.model.predict(test.frames, phases)[0]
        (rest_s, end_s), (rest_o, end_o) = (errors_after(m, truth, fraction, phases)
                                            for m in (static, mean))
        right = None if closest is None else (model.best_component == closest,
                                              int(np.argmax(seen.mode_weights)) == closest)
        out.append(((rest_s, rest_o), (end_s, end_o),
                    abs(seen.phase - float(test.phase[len(times) - 1])), right,
                    'none' if seen.trust is None else seen.trust.label()))
    return out


def split_results(n):
    """Return :func:`observe_split` of every method of split ``n`` of :data:`_work`."""
    splits, methods, fractions, phases, calibrate = _work
    split, out = splits[n], []
    for m in methods:
        model = m.fit(list(split.train), split.validation)
        if calibrate:
            model = calibrate_observation(model, list(split.train))
        out.append(observe_split(model, split, fractions, phases))
    return out


def evaluate_online(splits, methods, fractions=OBSERVED_FRACTIONS, n_phases=N_PHASES,
                    progress=None, calibrate=True, workers=1):
    """
    Return the :class:`OnlineRow` s of every method (``Method``) and fraction, in that order.

    Each method's model is fit on the split's training (and validation) demos, then
    calibrated on the training demos (``calibrate`` false: used as the fit gives it);
    progress(done, total) after each split.  ``workers`` > 1: the splits in that many forked
    processes (one BLAS thread each, as the caller should have), where the platform forks
    and this process runs no other thread (a fork copies only the calling thread, and a lock
    another one holds would stay held in the child); else in this one.  Every split is
    independent, so the rows are the same either way.
    """
    splits, methods = list(splits), list(methods)
    fractions = [float(f) for f in fractions]
    if not splits or not methods or not fractions:
        raise EvaluationError('the online evaluation needs splits, methods and fractions')
    if not all(0.0 < f < 1.0 for f in fractions):
        raise EvaluationError(f'observed fractions must lie in (0, 1), got {fractions}')
    global _work
    _work = (splits, methods, fractions, np.linspace(0.0, 1.0, check_n_phases(n_phases)),
             calibrate)
    workers = min(int(workers), len(splits))
    forks = (workers > 1 and 'fork' in multiprocessing.get_all_start_methods()
             and threading.active_count() == 1)
    # a worker that dies fails the call (BrokenProcessPool) instead of leaving it waiting
    pool = (ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context('fork'))
            if forks else None)
    done = []
    try:
        for out in (pool.map if pool else map)(split_results, range(len(splits))):
            done.append(out)
            if progress is not None:
                progress(len(done), len(splits))
    except BrokenProcessPool:
        raise EvaluationError(f'a worker process died (killed, out of memory?) after {len(done)} '
                              f'of {len(splits)} splits; fewer workers need less memory') from None
    finally:
        _work = None
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    results = {m.label: [out[i] for out in done] for i, m in enumerate(methods)}
    rows = []
    for m in methods:
        for f, fraction in enumerate(fractions):
            per_split = [r[f] for r in results[m.label]]
            rest, end, phase, right, trust = (list(x) for x in zip(*per_split))
            rows.append(OnlineRow(
                m.label, fraction, np.array(rest), np.array(end), np.array(phase),
                None if right[0] is None else np.array(right, dtype=bool), trust))
    return rows


def by_label(rows):
    """Return label -> its :class:`OnlineRow` s, in row order."""
    out = {}
    for r in rows:
        out.setdefault(r.label, []).append(r)
    return out


def percent(fraction):
    """Return an observed fraction as a percentage, to the digits that tell it (0.101: 10.1 %)."""
    return f'{np.format_float_positional(round(100 * fraction, 9), trim="-")} %'


def format_online_markdown(rows):
    """Return the table as markdown lines: means over the splits, mm; ratios observed / static."""
    head = ['method', 'observed', 'rest static [mm]', 'rest observed [mm]', 'rest ratio',
            'end static [mm]', 'end observed [mm]', 'end ratio', 'phase error (mean / max)',
            'right mode (static -> observed)', 'splits']
    lines = ['| ' + ' | '.join(head) + ' |', '|---' + '|---:' * (len(head) - 1) + '|']
    for r in rows:
        rest, end = 1e3 * r.rest.mean(axis=0), 1e3 * r.end.mean(axis=0)
        rest_ratio, end_ratio = r.ratios()
        mode = ('-' if r.right_mode is None else
                ' -> '.join(f'{100 * m:.0f} %' for m in r.right_mode.mean(axis=0)))
        lines.append(
            f'| {r.label} | {percent(r.fraction)} | {rest[0]:.1f} | {rest[1]:.1f} | '
            f'{rest_ratio:.2f}x | {end[0]:.1f} | {end[1]:.1f} | {end_ratio:.2f}x | '
            f'{r.phase_error.mean():.3f} / {r.phase_error.max():.3f} | {mode} | {len(r.rest)} |')
    return lines
