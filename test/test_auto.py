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
TPProMP.fit_auto: leave-one-demo-out choice on the user's demos.

It chooses frame set x basis size (x preprocessing).
"""

from dataclasses import replace
import multiprocessing
import os
import time

import numpy as np
import pytest
from tp_promp_ros.core import Basis, Demo, TPProMP, TPProMPError
from tp_promp_ros.core.auto import (
    Candidate, candidate_grid, demo_digest, describe, DROP_RATIO, DROP_SE, dropped, FIRST_ROUND,
    fit_auto, folds_of, format_table, held_out_error, MARGIN, preprocess, preprocessing_variants,
    ProgressLines, ranked, rounds, Score, validate, VALIDATION_TOL)
from tp_promp_ros.core.demos import states_at
from tp_promp_ros.core.model_file import load_model, save_model
from tp_promp_ros.core.preprocess import Pipeline, Segmentation
from tp_promp_ros.core.preprocess.segmentation import gripper_speed
from tp_promp_ros.datasets.realistic import REALISTIC, realistic_recordings
from tp_promp_ros.datasets.synthetic_tasks import shooting_with_truth

N_RBFS = (5, 7, 10)
Z = np.linspace(0.0, 1.0, 101)


def short(demo, n=23):
    """
    Resample the demo at n samples spread over its duration.

    A short recording, as a tracker at 10 Hz gives.
    """
    idx = np.linspace(0, len(demo.times) - 1, n).round().astype(int)
    return Demo(demo.times[idx], demo.states[idx], demo.frames, demo.name)


@pytest.fixture(scope='module')
def demos():
    """
    Six short shooting demos.

    The stroke is fixed in the puck->net pair frame, in neither object's own.
    """
    return [short(sd.demo) for sd in shooting_with_truth(6, seed=1)]


@pytest.fixture(scope='module')
def auto(demos):
    calls = []
    model = fit_auto(TPProMP, demos, n_rbfs=N_RBFS, progress=lambda *a: calls.append(a))[0]
    return model, calls


def by_candidate(model):
    return {Candidate(c['preprocessing'], c['frames'], c['n_rbf']): c
            for c in model.summary['auto']['candidates']}


def test_every_candidate_is_validated_and_the_best_is_fit_on_all_demos(demos, auto):
    model, calls = auto
    table = model.summary['auto']['candidates']
    assert [(c['frames'], c['n_rbf']) for c in table] == [
        (f, n) for f in ('objects', 'selected', 'all') for n in N_RBFS]
    # six demos: leave-one-demo-out; own frames, several times the error, stop after the first
    # round of folds, the others are scored on all six
    complete = [c for c in table if not c['dropped_after']]
    assert all(len(c['fold_errors_m']) == 6 and not c['failure'] for c in complete)
    out = [c for c in table if c['dropped_after']]
    assert out and all(c['frames'] == 'objects' and c['dropped_after'] == FIRST_ROUND == 3
                       and len(c['fold_errors_m']) == 3 for c in out)
    assert model.summary['auto']['folds'] == [[demos[i].name] for i in folds_of(demos)
                                              for i in i]
    best = min(complete, key=lambda c: c['error_m'])
    chosen = model.summary['auto']['chosen']
    lowest = model.summary['auto']['lowest_mean']
    assert (lowest['frames'], lowest['n_rbf'], lowest['error_m']) == (
        best['frames'], best['n_rbf'], best['error_m'])
    # the rule, by hand: the first row (simplest) within MARGIN paired standard errors of the best
    for row in complete:
        d = np.subtract(row['fold_errors_m'], best['fold_errors_m'])
        if d.mean() <= MARGIN * d.std(ddof=1) / np.sqrt(d.size):
            break
    assert ((chosen['frames'], chosen['n_rbf'], chosen['error_m'])
            == (row['frames'], row['n_rbf'], row['error_m']))
    assert (model.frame_set == chosen['frames'] != 'objects'
            and model.basis == Basis(n_rbf=chosen['n_rbf']))
    # own frames cannot hold a stroke aimed from the puck at the net: several times the error
    own = min(c['error_m'] for c in table if c['frames'] == 'objects')
    assert best['error_m'] < 0.5 * own
    reference = TPProMP.fit(demos, basis=Basis(n_rbf=chosen['n_rbf']), frames=chosen['frames'])
    np.testing.assert_array_equal(model.predict(demos[0].frames, Z)[0],
                                  reference.predict(demos[0].frames, Z)[0])
    # progress: each candidate once, as it is done (the dropped ones after the first round)
    assert [(i, n) for i, n, _ in calls] == [(i + 1, len(table)) for i in range(len(table))]
    assert [s.candidate.n_rbf for *_, s in calls[:len(out)]] == [c['n_rbf'] for c in out]
    assert sorted((s.candidate.frames, s.candidate.n_rbf) for *_, s in calls) == sorted(
        (c['frames'], c['n_rbf']) for c in table)


def test_folds_hold_every_demo_once_whatever_their_order():
    """
    Up to MAX_FOLDS demos each is a fold; with more, MAX_FOLDS folds of about equal size.

    Which demos share a fold depends on their content alone: reordered or renamed, the same.
    """
    many = [short(sd.demo) for sd in shooting_with_truth(23, seed=4)]
    assert folds_of(many[:6]) != [[i] for i in range(6)]  # by digest, not by position
    assert sorted(folds_of(many[:6])) == [[i] for i in range(6)]
    folds = folds_of(many)
    assert len(folds) == 10 and sorted(len(f) for f in folds) == [2] * 7 + [3] * 3
    assert sorted(i for f in folds for i in f) == list(range(23))
    shuffled = [many[i] for i in np.random.default_rng(0).permutation(23)]
    renamed = [Demo(d.times, d.states, d.frames, f'take_{k}') for k, d in enumerate(many)]
    for other in (shuffled, renamed):
        digests = [sorted(demo_digest(other[i]) for i in f) for f in folds_of(other)]
        assert digests == [sorted(demo_digest(many[i]) for i in f) for f in folds]
    assert rounds(6) == [3, 6] and rounds(10) == [3, 6, 10] and rounds(3) == [3]


def test_k_fold_errors_are_each_folds_demos_against_a_fit_on_the_others():
    many = [short(sd.demo) for sd in shooting_with_truth(8, seed=5)]
    # a tolerance looser than VALIDATION_TOL reaches the fold fits as given
    model = fit_auto(TPProMP, many, frame_sets=('selected',), n_rbfs=(5,), max_folds=3,
                     tol=3 * VALIDATION_TOL)[0]
    folds = folds_of(many, 3)
    assert model.summary['auto']['folds'] == [[many[i].name for i in f] for f in folds]
    assert '3-fold cross-validation' in model.summary['auto']['metric']
    by_hand = []
    for fold in folds:
        fit = TPProMP.fit([d for i, d in enumerate(many) if i not in fold], basis=Basis(n_rbf=5),
                          frames='selected', tol=3 * VALIDATION_TOL)
        by_hand.append(np.mean([held_out_error(fit, many[i], Z) for i in fold]))
    np.testing.assert_allclose(model.summary['auto']['candidates'][0]['fold_errors_m'], by_hand,
                               rtol=1e-12)


def largest_fold(demos, max_folds):
    """Return the demos of the largest of the folds, named as a fold's failure names them."""
    return ', '.join(repr(demos[i].name) for i in max(folds_of(demos, max_folds), key=len))


def test_fold_fits_in_worker_processes_give_the_validation_of_one_process():
    """Bit for bit: every fold error, failure and round, and the choice (seconds aside)."""
    many = [short(sd.demo) for sd in shooting_with_truth(8, seed=5)]
    d = many[2]
    many[2] = Demo(d.times, d.states, {**d.frames, 'puck': d.frames['net']}, 'on_net')
    tables = []
    for workers in (1, 2):
        auto = fit_auto(TPProMP, many, n_rbfs=(5, 7), max_folds=3, workers=workers)[0].summary[
            'auto']
        rows = [{k: v for k, v in row.items() if k != 'seconds'} for row in auto['candidates']]
        tables.append((rows, auto['chosen'], auto['lowest_mean']))
    assert tables[0] == tables[1]
    rows = {r['frames'] + str(r['n_rbf']): r for r in tables[0][0]}
    assert "'on_net'" in rows['all5']['failure'] and len(rows['objects5']['fold_errors_m']) == 3


def test_up_to_max_folds_demos_the_first_fit_decides_whether_workers_fit_the_folds(monkeypatch):
    """
    6 demos, 6 folds: a pool where the first fit says the round outlasts PARALLEL_MIN_S.

    The pool here fits in this process (that workers give the same numbers is the test above's):
    the rounds, the candidates dropped and the errors are those of one process either way.
    """
    import tp_promp_ros.core.auto as auto
    demos = [short(sd.demo) for sd in shooting_with_truth(6, seed=5)]
    pools = []

    class InProcess:
        def __init__(self, workers, demos):
            pools.append(workers)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            pass

        def submit(self, fit, model_cls, candidate, set_key, train, held_out, phases, options):
            error = fit(model_cls, candidate, train, held_out, phases, options)
            return lambda: (error, '', 0.0)

    monkeypatch.setattr(auto, 'FoldWorkers', InProcess)
    tables = []
    for workers, least_s in ((1, 0.0), (2, np.inf), (2, 0.0)):
        monkeypatch.setattr(auto, 'PARALLEL_MIN_S', least_s)
        scores = validate(TPProMP, demos, candidate_grid(('objects', 'all'), (5, 7)),
                          {'none': None}, {}, workers=workers)[0]
        tables.append([(s.fold_errors, s.failure, s.dropped_after) for s in scores])
        assert pools == ([2] if (workers, least_s) == (2, 0.0) else [])  # one process, then two
    # both rounds, and the candidates dropped after the first, alike
    assert tables[0] == tables[1] == tables[2]
    assert sorted(len(errors) for errors, *_ in tables[0]) == [3, 3, 6, 6]


def test_a_fold_fit_failing_in_a_worker_fails_every_candidate_sharing_it_as_in_one_process():
    """
    Seven pick-and-place demos in 2 folds, 2 mixture modes: the fold of 4 leaves 3 to train on.

    'selected' takes the frames 'objects' fits, so it reads that failed fit in a worker too.
    """
    demos = [r.demo() for r in realistic_recordings('pick_place', 7, seed=11)]
    grid = candidate_grid(('objects', 'selected'), (5,))
    failure = (f'fold {largest_fold(demos, 2)} left out: mixture: 2 components need at least 4 '
               'demos (2 per component), got 3')
    for workers in (1, 2):
        scores = validate(TPProMP, demos, grid, {'none': None}, {'n_components': 2}, max_folds=2,
                          workers=workers, drop_se=np.inf)[0]
        assert [(s.fold_errors, s.failure) for s in scores] == [([], failure)] * 2
        with pytest.raises(TPProMPError) as raised:
            fit_auto(TPProMP, demos, frame_sets=('objects', 'selected'), n_rbfs=(5,), max_folds=2,
                     workers=workers, n_components=2)
        assert str(raised.value) == (
            f'auto: no candidate could be validated and fit; none / objects / n_rbf 5: {failure};'
            f' none / selected / n_rbf 5: {failure}')


class DiesInAWorker(TPProMP):
    """A TPProMP whose fits with every frame ('all') kill the worker process they run in."""

    @classmethod
    def fit(cls, demos, **options):
        if options['frames'] == 'all' and multiprocessing.parent_process() is not None:
            time.sleep(2.0)  # after the round's other fits: they score
            os._exit(9)
        return super().fit(demos, **options)


def test_a_worker_dead_in_a_round_fails_the_later_rounds_fits_with_why():
    """
    8 demos in 4 folds, 'all' kills its worker in the first round: the pool is broken.

    'selected', scored on the first round's 3 folds, fails on the fourth, as 'all' did.
    """
    many = [short(sd.demo) for sd in shooting_with_truth(8, seed=5)]
    with pytest.raises(TPProMPError) as raised:
        fit_auto(DiesInAWorker, many, frame_sets=('selected', 'all'), n_rbfs=(5,), max_folds=4,
                 workers=2)
    died = ("auto: a validation worker process died (out of memory? or a script's own code "
            "outside if __name__ == '__main__':, which every 'spawn' worker runs again); "
            'validate in one process (workers 1), on fewer demos or with smaller n_rbf')
    assert str(raised.value) == ('auto: no candidate could be validated and fit; none / selected'
                                 f' / n_rbf 5: {died}; none / all / n_rbf 5: {died}')


def test_a_candidate_far_behind_after_a_round_is_dropped_and_never_chosen():
    near = [0.050, 0.060, 0.040]
    behind = [e + 0.020 + 0.001 * k for k, e in enumerate(near)]  # 20 - 22 mm worse on each fold
    noisy = [0.050, 0.115, 0.066]  # worse on average, but within the noise
    close = [e + 0.005 + 0.0001 * k for k, e in enumerate(near)]  # steadily, but only 10 % worse
    rows = scores(near, behind, noisy, close)
    assert [s.candidate.n_rbf for s in dropped(rows)] == [2]
    assert dropped(rows, drop_se=1e9) == []
    rows[1].dropped_after = 3
    assert [s.candidate.n_rbf for s in ranked(rows, margin=1e9)] == [1, 4, 3]
    line = format_table([rows[1].as_dict()])[1]
    assert line.endswith('(dropped after 3 folds: behind the lowest mean)')
    assert DROP_SE > 2 * MARGIN and DROP_RATIO > 1


def scores(*fold_errors, failed=()):
    """Score rows for candidates 'none / objects / n_rbf k' (k = 1, 2, ...) in grid order."""
    return [Score(Candidate('none', 'objects', k + 1), list(e), failure='x' if k in failed else '')
            for k, e in enumerate(fold_errors)]


def test_the_simplest_candidate_within_the_margin_is_chosen_over_a_lucky_lowest_mean():
    simple = [0.050, 0.060, 0.040, 0.070, 0.055, 0.045]
    # lower mean by 3 mm, but the fold differences scatter by 16 mm: within the noise
    lucky = [0.030, 0.075, 0.030, 0.050, 0.070, 0.046]
    # lower mean by 3 mm on every fold: a real improvement
    better = [e - 0.003 for e in simple]
    assert np.mean(lucky) < np.mean(simple)
    assert ranked(scores(simple, lucky))[0].candidate.n_rbf == 1
    assert ranked(scores(simple, lucky), margin=0.0)[0].candidate.n_rbf == 2
    assert ranked(scores(simple, better))[0].candidate.n_rbf == 2
    # after the choice, the fallbacks by mean error; a failed candidate is never tried
    order = ranked(scores(simple, lucky, better, simple, failed=(2,)))
    assert [s.candidate.n_rbf for s in order] == [1, 2, 4]
    # an exact tie goes to the simpler candidate, with any margin
    assert ranked(scores(simple, simple), margin=0.0)[0].candidate.n_rbf == 1
    assert ranked(scores(simple, failed=(0,))) == []


def test_a_candidate_whose_error_is_not_a_number_is_out_as_a_failed_one():
    near, behind = [0.050, 0.060, 0.040], [0.075, 0.081, 0.062]
    assert [s.candidate.n_rbf for s in dropped(scores([np.nan] * 3, near, behind))] == [3]
    assert [s.candidate.n_rbf for s in ranked(scores([np.nan] * 3, near, behind))] == [2, 3]


def test_a_bad_margin_is_refused(demos):
    for margin in (-0.5, float('nan')):
        with pytest.raises(TPProMPError, match='margin must be a finite number >= 0'):
            fit_auto(TPProMP, demos, n_rbfs=(5,), margin=margin)[0]
    # and so are fold and phase counts no validation can run with, before it runs
    for option, value, least in (('max_folds', 1, 2), ('max_folds', 0, 2), ('phases', 0, 1),
                                 ('phases', 2.5, 1)):
        with pytest.raises(TPProMPError, match=f'auto: {option} must be an int >= {least}, got '
                                               f'{value}'):
            fit_auto(TPProMP, demos, n_rbfs=(5,), **{option: value})


def test_the_held_out_error_is_the_left_out_demo_against_its_prediction(demos, auto):
    model, _ = auto
    row = by_candidate(model)[Candidate('none', 'selected', 7)]
    by_hand = []
    for (k,) in folds_of(demos):  # one demo each, in the folds' order
        fold = TPProMP.fit(demos[:k] + demos[k + 1:], basis=Basis(n_rbf=7), frames='selected',
                           tol=VALIDATION_TOL)
        by_hand.append(np.linalg.norm(fold.predict(demos[k].frames, Z)[0]
                                      - states_at(demos[k], Z), axis=1).mean())
    np.testing.assert_allclose(row['fold_errors_m'], by_hand, rtol=1e-12)
    assert row['error_m'] == pytest.approx(np.mean(by_hand), rel=1e-12)


def test_the_reported_folds_are_the_validated_ones_for_seven_d_demos_too():
    # made again for the validation, a 7-D demo's quaternions are normalised again and a last
    # bit may change, and with it the digest order of the folds: the summary named the folds
    # of the demos as given, its errors were those of the others, permuted (N <= max_folds)
    # or of other demos altogether (N > max_folds)
    from tp_promp_ros.datasets.realistic import realistic_split
    train = realistic_split('pouring', seed=0, n_train=8, n_test=1).train
    demos = [r.demo() for r in train]
    for max_folds in (8, 4):
        model, _ = fit_auto(TPProMP, demos, frame_sets=('objects',), n_rbfs=(7,),
                            max_folds=max_folds)
        auto = model.summary['auto']
        folds = folds_of(demos, max_folds)
        assert auto['folds'] == [[demos[i].name for i in fold] for fold in folds]
        by_hand = []
        for fold in folds:
            rest = [d for i, d in enumerate(demos) if i not in fold]
            fit = TPProMP.fit(rest, basis=Basis(n_rbf=7), tol=VALIDATION_TOL)
            by_hand.append(np.mean([held_out_error(fit, demos[i], Z) for i in fold]))
        np.testing.assert_allclose(auto['candidates'][0]['fold_errors_m'], by_hand, rtol=1e-9)


def test_a_mixture_of_a_given_count_is_scored_by_the_mode_nearest_each_held_out_demo():
    from tp_promp_ros.datasets.realistic import realistic_split
    # the realistic pours, 3 of each: scored by the most probable mode (a coin toss between
    # the two) the chosen fit blended the pours on 13 of 20 seeds, seed 0 among them
    for seed in (0, 1):
        train = realistic_split('pouring', seed=seed, n_test=1).train
        demos = [r.demo() for r in train]
        model, _ = fit_auto(TPProMP, demos, n_components=2)
        labels, pours = model.train_labels, [r.mode for r in train]
        assert len(set(zip(labels, pours))) == 2, (seed, labels, pours)
        auto = model.summary['auto']
        assert '(of the mode nearest it: a mixture of the given count)' in auto['metric']
        # the first fold's error by hand: the held-out demo against each mode of the others'
        chosen = Candidate(*(auto['chosen'][k] for k in ('preprocessing', 'frames', 'n_rbf')))
        (k,) = folds_of(demos)[0]
        fold = TPProMP.fit(demos[:k] + demos[k + 1:], basis=Basis(n_rbf=chosen.n_rbf),
                           frames=chosen.frames, n_components=2, tol=VALIDATION_TOL)
        truth = states_at(demos[k], Z)[:, :3]
        errors = [np.linalg.norm(m.mean[:, :3] - truth, axis=1).mean()
                  for m in fold.predict_modes(demos[k].frames, Z)]
        assert by_candidate(model)[chosen]['fold_errors_m'][0] == pytest.approx(min(errors),
                                                                                rel=1e-9)
        assert held_out_error(fold, demos[k], Z) == pytest.approx(errors[0], rel=1e-12)


def test_a_preprocessing_is_scored_against_the_recording_as_given(demos):
    """
    Score a preprocessing against the recordings as given.

    A crop that cuts off the slow start and end of every demo looks good
    against cropped demos, not against the recordings: the comparison with the
    recordings as given exposes it and it is not chosen.
    """
    fastest = min(gripper_speed(d.times, d.states).max() for d in demos)
    cut = Pipeline(segmentation=Segmentation(threshold=0.3 * fastest,
                                             rest_threshold=0.25 * fastest, min_rest=0.0,
                                             min_duration=0.0, glitch_threshold=None),
                   dt=0.1, alignment='normalize', n_sigma=None)
    model, report = fit_auto(TPProMP, demos, frame_sets=('selected',), n_rbfs=(7,),
                             pipelines={'none': None, 'cut': cut})
    rows = by_candidate(model)
    assert report is None and model.summary['auto']['chosen']['preprocessing'] == 'none'
    kept = preprocess(cut, demos)[0]
    assert [k.name for k in kept] == [d.name for d in demos]
    assert max(k.duration / d.duration for k, d in zip(kept, demos)) < 0.9  # the cut is real
    cut_errors, cut_against_cut = [], []
    for (k,) in folds_of(demos):
        fold = TPProMP.fit(preprocess(cut, demos[:k] + demos[k + 1:])[0], basis=Basis(n_rbf=7),
                           frames='selected', tol=VALIDATION_TOL)
        cut_errors.append(held_out_error(fold, demos[k], Z))
        cut_against_cut.append(held_out_error(fold, kept[k], Z))
    # far behind after the first round of folds, the cut is dropped there
    scored = rows[Candidate('cut', 'selected', 7)]['fold_errors_m']
    assert len(scored) in (3, 6)
    np.testing.assert_allclose(scored, cut_errors[:len(scored)], rtol=1e-12)
    assert (np.mean(cut_errors) > 1.5 * rows[Candidate('none', 'selected', 7)]['error_m']
            > np.mean(cut_against_cut))


def test_fold_options_reach_the_fold_fits_only(demos):
    fulls = []

    def one_iteration(full):
        fulls.append(full)
        return {'max_iter': 1}

    model = fit_auto(TPProMP, demos, frame_sets=('objects',), n_rbfs=(7,),
                     fold_options=one_iteration)[0]
    assert (len(fulls) == 1 and fulls[0].summary['n_iter'] > 1
            and model.summary['n_iter'] == fulls[0].summary['n_iter'])
    by_hand = [held_out_error(TPProMP.fit(demos[:k] + demos[k + 1:], basis=Basis(n_rbf=7),
                                          max_iter=1, tol=VALIDATION_TOL), demos[k], Z)
               for (k,) in folds_of(demos)]
    np.testing.assert_allclose(model.summary['auto']['candidates'][0]['fold_errors_m'], by_hand,
                               rtol=1e-12)


def test_a_candidate_that_cannot_be_scored_says_why_and_is_not_chosen(demos):
    """
    A demo whose puck lies on the net.

    No pair frame in its scene, so only own frames can predict it.
    """
    d = demos[2]
    on_net = Demo(d.times, d.states, {**d.frames, 'puck': d.frames['net']}, 'on_net')
    model = fit_auto(TPProMP, demos[:2] + [on_net] + demos[3:], n_rbfs=(7,))[0]
    rows = {c['frames']: c for c in model.summary['auto']['candidates']}
    assert (rows['all']['error_m'] is None and "'on_net'" in rows['all']['failure']
            and 'coincide' in rows['all']['failure'])
    assert (rows['objects']['error_m'] > 0
            and model.frame_set == model.summary['auto']['chosen']['frames'] != 'all')
    lines = describe(model.summary['auto'])
    assert lines[0].startswith('auto: mean position distance (m) of the predicted mean '
                               'to the left-out demo as given')
    assert 'failed' in lines[4] and lines[4].endswith(rows['all']['failure'])
    assert lines[list(rows).index(model.frame_set) + 2].endswith('<- chosen')
    assert lines[-1].startswith(
        f'auto: chose preprocessing none, frames {model.frame_set}, n_rbf 7: ')


def test_the_table_survives_the_model_file(tmp_path, auto):
    model, _ = auto
    loaded = load_model(save_model(model, tmp_path / 'auto.npz'), TPProMP)
    table = model.summary['auto']  # all but the timings (model_file.TIMING_KEYS)
    assert loaded.summary['auto'] == {
        **{k: v for k, v in table.items() if k != 'seconds'},
        'candidates': [{k: v for k, v in row.items() if k != 'seconds'}
                       for row in table['candidates']]}
    # its text says '-' where it printed the times
    lines, read = describe(table), describe(loaded.summary['auto'])
    assert len(read) == len(lines) and read[-1] == lines[-1][:lines[-1].rindex(' in ')]
    for row, printed, reread in zip(table['candidates'], lines[2:], read[2:]):
        changed = [(a, b) for a, b in zip(printed.split(), reread.split()) if a != b]
        assert changed == [(f'{row["seconds"]:.2f}', '-')], (printed, reread)
    assert all(np.isnan(Score.from_dict(r).seconds) for r in loaded.summary['auto']['candidates'])


def test_bad_requests_say_what_is_wrong(demos):
    with pytest.raises(TPProMPError, match='leave-one-demo-out needs at least 3 demos, got 2'):
        fit_auto(TPProMP, demos[:2])[0]
    with pytest.raises(TPProMPError, match=r'frame sets must be among '
                                           r"\['objects', 'selected', 'all'\], got 'pairs'"):
        fit_auto(TPProMP, demos, frame_sets=('pairs',))[0]
    with pytest.raises(TPProMPError, match='n_rbf candidates must be positive integers, got 0'):
        fit_auto(TPProMP, demos, n_rbfs=(0, 5))[0]


def test_folds_that_leave_a_fold_too_few_demos_to_train_on_are_refused_before_validating(demos):
    """
    3 demos in 2 folds: the fold of 2 trains on 1.

    fit_auto refuses them up front; a validation of them says which fold failed.
    """
    with pytest.raises(TPProMPError) as raised:
        fit_auto(TPProMP, demos[:3], n_rbfs=(5,), max_folds=2)
    assert str(raised.value) == (
        'auto: with max_folds 2, 3 demos make folds of up to 2, which leave 1 to train on, and a '
        'fold trains on 2 or more: give max_folds 3 (leave-one-demo-out) or 4 demos or more')
    # either is enough: folds of 2 of 4 demos, leave-one-demo-out of 3
    for some, max_folds in ((demos[:4], 2), (demos[:3], 3)):
        model = fit_auto(TPProMP, some, frame_sets=('objects',), n_rbfs=(5,),
                         max_folds=max_folds)[0]
        assert [len(f) for f in model.summary['auto']['folds']] == [len(some) - 2] * max_folds
    score = validate(TPProMP, demos[:3], candidate_grid(('objects',), (5,)), {'none': None}, {},
                     max_folds=2)[0][0]
    assert score.failure == (f'fold {largest_fold(demos[:3], 2)} left out: need at least 2 '
                             'demonstrations, got 1')


def test_progress_lines_say_how_far_the_validation_got_and_the_best_so_far(demos):
    every, throttled, dropping = [], [], []
    # a margin that large drops nothing: both are scored on every fold
    model = fit_auto(TPProMP, demos, frame_sets=('objects', 'selected'), n_rbfs=(5,),
                     margin=1e9, progress=ProgressLines(every.append, every_s=0.0))[0]
    fit_auto(TPProMP, demos, frame_sets=('objects', 'selected'), n_rbfs=(5,),
             progress=ProgressLines(throttled.append, every_s=3600.0))
    rows = model.summary['auto']['candidates']
    assert [line.split(' candidates')[0] for line in every] == ['auto: 1/2', 'auto: 2/2']
    assert every[0].endswith(
        f'best so far none / objects / n_rbf 5: {1e3 * rows[0]["error_m"]:.2f} mm')
    assert every[1].endswith(
        f'best so far none / selected / n_rbf 5: {1e3 * rows[1]["error_m"]:.2f} mm')
    assert len(throttled) == 1 and throttled[0].startswith('auto: 2/2 candidates validated in ')
    # own frames dropped after the first round: done first, and never the best so far
    fit_auto(TPProMP, demos, frame_sets=('objects', 'selected'), n_rbfs=(5,),
             progress=ProgressLines(dropping.append, every_s=0.0))
    assert dropping[0].endswith(
        's, 1 dropped after their first folds; best so far none scored on every fold yet')
    assert dropping[1].endswith(every[1].split('; ')[-1])
    assert 'dropped' not in ' '.join(every)


def test_a_choice_other_than_the_lowest_mean_is_explained(demos):
    """Any margin large enough takes the simplest candidate; the log says what it passed over."""
    model = fit_auto(TPProMP, demos, frame_sets=('objects', 'selected'), n_rbfs=(5,),
                     margin=1e9)[0]
    auto = model.summary['auto']
    assert auto['chosen']['frames'] == model.frame_set == 'objects'
    assert auto['lowest_mean']['frames'] == 'selected'
    assert auto['lowest_mean']['error_m'] < auto['chosen']['error_m']
    lines = describe(auto)
    assert lines[-2] == (
        f'auto: lowest mean none / selected / n_rbf 5: '
        f'{1e3 * auto["lowest_mean"]["error_m"]:.2f} mm; the simplest candidate within 1e+09 '
        'paired standard errors of the lowest mean (least preprocessing, then fewest frames, '
        'then fewest RBFs)')
    assert lines[-1].startswith('auto: chose preprocessing none, frames objects, n_rbf 5: ')


def test_a_preprocessing_with_the_same_training_sets_reuses_its_twins_errors():
    """
    Recordings with no rest to crop: 'crop+dtw' trains every fold on what 'dtw' does.

    Its rows are 'dtw''s errors, not fits of their own; with rests to crop they are fits.
    """
    pipelines = preprocessing_variants(Pipeline())
    grid = candidate_grid(('objects',), (5,), tuple(pipelines))

    def table(max_rest):
        config = replace(REALISTIC, max_rest=max_rest)
        demos = [r.demo() for r in realistic_recordings('pick_place', 6, seed=8, config=config)]
        scores = validate(TPProMP, demos, grid, pipelines, {}, drop_se=np.inf)[0]
        return {s.candidate.preprocessing: s for s in scores}, demos

    still, demos = table(0.0)
    assert [still[p].same_as for p in pipelines] == ['', '', '', 'dtw']
    assert still['crop+dtw'].fold_errors == still['dtw'].fold_errors
    assert still['crop+dtw'].seconds == 0.0 < still['dtw'].seconds
    assert format_table([still['crop+dtw'].as_dict()])[1].endswith(
        '(the same training demos as dtw)')
    # scored on its own, without its twin, the same errors
    alone = validate(TPProMP, demos, grid[3:], {'crop+dtw': pipelines['crop+dtw']}, {})[0][0]
    assert alone.same_as == '' and alone.fold_errors == still['dtw'].fold_errors
    rested, _ = table(1.0)
    assert [rested[p].same_as for p in pipelines] == ['', '', '', '']
    assert rested['crop+dtw'].fold_errors != rested['dtw'].fold_errors


def test_a_frame_set_that_fits_the_frames_of_an_earlier_one_reuses_its_errors(monkeypatch):
    """
    On pick-and-place 'selected' picks each object's own frame: 'objects' fits, to the bit.

    Its fold errors are those 'objects' scored, and the same as validated on its own; it
    makes no fit of its own (counted, not timed: a loaded CI host once made a reused
    error's seconds exceed a fit's).
    """
    import tp_promp_ros.core.auto as auto
    fits = []
    fit = auto.fold_fit_error
    monkeypatch.setattr(auto, 'fold_fit_error', lambda *a: fits.append(a[1]) or fit(*a))
    demos = [r.demo() for r in realistic_recordings('pick_place', 6, seed=11)]
    model = TPProMP.fit(demos, basis=Basis(5), frames='selected')
    assert model.frame_names == ('object_a', 'object_b')
    grid = candidate_grid(('objects', 'selected'), (5, 7))
    both = validate(TPProMP, demos, grid, {'none': None}, {}, drop_se=np.inf)[0]
    in_both, fits[:] = list(fits), []
    alone = validate(TPProMP, demos, grid[2:], {'none': None}, {}, drop_se=np.inf)[0]
    assert [s.fold_errors for s in both[2:]] == [s.fold_errors for s in both[:2]]
    assert [s.fold_errors for s in both[2:]] == [s.fold_errors for s in alone]
    # every fit of both is an 'objects' one, 6 folds x 2 sizes; alone 'selected' fits as many
    assert [c.frames for c in in_both] == ['objects'] * 12 and len(fits) == 12


def test_fold_fits_stopped_at_the_validation_tolerance_score_as_converged_ones(monkeypatch):
    """
    The fold errors of fits stopped at VALIDATION_TOL lie within 0.1 mm of converged EM's.

    Realistic pouring recordings, each at phases of its own: the stopping estimate counts the
    last change itself, so most fold fits stop after their second iteration, a fraction of
    the tolerance from where EM converges.
    """
    demos = [Demo(r.times, r.states[:, :3], dict(r.frames), r.name)
             for r in realistic_recordings('pouring', 6, seed=3)]
    grid = candidate_grid(('objects', 'all'), (7,))
    stopped = validate(TPProMP, demos, grid, {'none': None}, {}, drop_se=np.inf)[0]
    monkeypatch.setattr('tp_promp_ros.core.auto.VALIDATION_TOL', 1e-8)
    converged = validate(TPProMP, demos, grid, {'none': None}, {}, drop_se=np.inf)[0]
    for s, c in zip(stopped, converged):
        assert len(s.fold_errors) == 6 and s.fold_errors != c.fold_errors
        np.testing.assert_allclose(s.fold_errors, c.fold_errors, rtol=0, atol=1e-4)
