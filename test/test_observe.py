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

"""Online prediction (core/observe.py): phase and speed, conditioning, trust, modes (issue 21)."""

import re
from types import MappingProxyType

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from tp_promp_ros.core import Demo, FrameError, RigidTransform, TPProMP, TPProMPError
from tp_promp_ros.core.demos import states_at, ViaPoint
from tp_promp_ros.core.model_file import load_model, save_model
from tp_promp_ros.core.observe import (
    calibrate_observation,
    conditioned_on,
    duration_estimate,
    duration_grid,
    DURATION_RATES,
    duration_terms,
    end_kept,
    ERROR_PHASES,
    errors_after,
    fused_log_likelihood,
    joint_log_likelihood,
    keeps_end,
    latest_mode_log_weights,
    latest_state_log_likelihood,
    logsumexp,
    MAX_OBSERVED,
    median_duration,
    MODE_ENDS,
    MODE_EVIDENCE,
    modes_ended,
    N_DURATIONS,
    nearest_mode,
    observation_noise,
    observation_updates,
    observed_part,
    plain_keeps_end,
    SAMPLE_COUNTS,
    static_end,
    Trust,
    TRUST_KEY,
)

Z = np.linspace(0.0, 1.0, 51)


def reach(rng, duration, side=0.0, name='demo', rate=20.0, end=0.0):
    """
    Return a demo from object a to object b at ``duration`` s: a minimum-jerk arc.

    The arc bulges sideways by ``side`` m (the mode) and 0.1 m up, and ends ``end`` m beside
    object b (along x); the objects are placed at random around fixed spots; 1 mm noise.
    """
    a = np.array([0.4, -0.2, 0.0]) + rng.normal(0.0, 0.03, 3) * [1, 1, 0]
    b = np.array([0.5, 0.2, 0.0]) + rng.normal(0.0, 0.03, 3) * [1, 1, 0]
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate)
    u = t / t[-1]
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    bump = np.sin(np.pi * s)[:, None]
    path = a + s[:, None] * (b + [end, 0.0, 0.0] - a) + bump * [side, 0.0, 0.1]
    states = path + rng.normal(0.0, 0.001, path.shape)
    yaw = rng.uniform(-0.2, 0.2, 2) / 2
    frames = {o: RigidTransform.from_pose(p, [0.0, 0.0, np.sin(h), np.cos(h)])
              for o, p, h in zip('ab', (a, b), yaw)}
    return Demo(t, states, frames, name)


def with_summary(model, **changes):
    """Return a copy of ``model`` with these summary entries (None: removed)."""
    summary = {k: v for k, v in {**model.summary, **changes}.items() if v is not None}
    return model.replaced(summary=summary)


@pytest.fixture(scope='module')
def reaches():
    rng = np.random.default_rng(4)
    train = [reach(rng, d, name=f'demo_{i}') for i, d in enumerate([1.6, 2.0, 2.4, 2.8, 3.2])]
    return train, reach(rng, 2.6, name='test')


@pytest.fixture(scope='module')
def model(reaches):
    return TPProMP.fit(reaches[0])


def test_observe_recovers_the_phase_and_duration_and_leaves_the_model(reaches, model):
    _, test = reaches
    before = [(c.mean.copy(), c.cov.copy()) for c in model.components], model.duration
    times, states = observed_part(test, 0.4)
    seen = model.observe(test.frames, times, states)
    assert seen.duration == pytest.approx(2.6, rel=0.06)  # prior: 1.6 - 3.2 s
    assert abs(seen.phase - times[-1] / 2.6) < 0.02
    assert seen.model.duration == seen.duration and np.isfinite(seen.log_likelihood)
    for (mean, cov), c in zip(before[0], model.components):
        assert np.array_equal(mean, c.mean) and np.array_equal(cov, c.cov)
    assert model.duration == before[1] and TRUST_KEY not in model.summary
    # a given duration is used as is
    assert model.observe(test.frames, times, states, duration=3.0).duration == 3.0


def test_an_observed_stream_is_kept_no_denser_than_the_training_demos(reaches, model):
    _, test = reaches
    assert model.summary['sample_period_s'] == pytest.approx(0.05)  # the demos at 20 Hz
    # the motion's first 0.6 s at 60 Hz: every third sample, as the demos have it
    times = np.arange(37) / 60.0
    states = states_at(test, times / test.duration)
    seen = model.observe(test.frames, times, states)
    as_demos = model.observe(test.frames, times[::3], states[::3])
    # (at the demos' own rate nothing is dropped: 13 of 13)
    assert len(seen.phases) == 13 and np.array_equal(seen.phases, as_demos.phases)
    assert seen.duration == as_demos.duration
    assert np.array_equal(seen.model.components[0].mean, as_demos.model.components[0].mean)
    # a model file from before the period was stored: MAX_OBSERVED evenly spaced samples
    assert len(with_summary(model, sample_period_s=None).observe(
        test.frames, times, states).phases) == MAX_OBSERVED == 16


def test_the_joint_density_is_computed_only_where_it_is_read(reaches, model, monkeypatch):
    import tp_promp_ros.core.observe as module
    train, test = reaches
    times, states = observed_part(test, 0.25)  # 14 samples: none dropped
    shapes = []  # the phases (G, n) of every likelihood computed

    def counted(fitted, frames, phases, *args, **kwargs):
        shapes.append(phases.shape)
        return fused_log_likelihood(fitted, frames, phases, *args, **kwargs)

    monkeypatch.setattr(module, 'fused_log_likelihood', counted)
    # the prior's duration (rate 0) with one mode, or with two weighed by the latest sample
    for fitted, evidence in ((model, 'all'), (TPProMP.fit(train, n_components=2), 'latest')):
        stored = {'fractions': [0.25], 'trust': [None], 'duration_rate': 0.0,
                  'mode_evidence': evidence}
        lazy = with_summary(fitted, **{TRUST_KEY: stored})
        shapes.clear()
        # the caller's own arrays and scene, changed after the call, are not what is read
        t, y, scene = times.copy(), states.copy(), dict(test.frames)
        seen = lazy.observe(scene, t, y)
        t *= 2.0
        y += 0.5
        scene['a'] = scene['b']
        assert shapes == [(N_DURATIONS, 1)]  # the latest sample's densities alone
        grid, log_prior, loglik, latest = duration_terms(lazy, test.frames, times, states)
        T, weights, total = duration_estimate(lazy, grid, log_prior, loglik)
        assert seen.duration == T  # the prior's median
        assert np.allclose(seen.mode_weights, np.exp(latest_mode_log_weights(
            lazy, log_prior, latest)), rtol=0, atol=1e-12)
        if evidence == 'all':  # one mode: as the joint has it, 1
            assert np.allclose(seen.mode_weights, weights, rtol=0, atol=1e-12)
        shapes.clear()
        assert seen.log_likelihood == total and shapes == [(N_DURATIONS, 14)]  # when read, once
        assert seen.log_likelihood == total and shapes == [(N_DURATIONS, 14)]
    # a duration estimated from the samples reads it at once
    shapes.clear()
    model.observe(test.frames, times, states)
    assert shapes == [(N_DURATIONS, 14)]


def test_of_many_demos_at_most_max_held_out_are_held_out_evenly_spread(reaches, model):
    train, _ = reaches
    fits = []

    def fit(demos):
        fits.append([d.name for d in demos])
        return TPProMP.fit(demos)

    calibrated = calibrate_observation(model, train, fit, max_held_out=3)
    names = [d.name for d in train]
    # demos 0, 2 and 4 of 5, each by a fit on all the others
    assert fits == [[n for n in names if n != names[k]] for k in (0, 2, 4)]
    assert TRUST_KEY in calibrated.summary
    fits.clear()
    calibrate_observation(model, train, fit)  # MAX_HELD_OUT = 10: every one of 5
    assert len(fits) == 5


def test_the_calibrations_candidates_are_checked_before_any_fit(reaches, model):
    train, _ = reaches

    def fit(demos):
        raise AssertionError('fit before the arguments were checked')

    for argument, message in [
            ({'max_held_out': 1}, r'max_held_out must be an int >= 2 \(the paired standard '
                                  r'errors need two demos\), got 1'),
            ({'fractions': ()}, r'fractions must be a non-empty sequence of numbers in \(0, 1\), '
                                r'got \[\]'),
            ({'fractions': (0.3, 1.0)}, r'fractions must be .* got \[0.3, 1.0\]'),
            ({'rates': ()}, r'rates must be a non-empty sequence of numbers in \[0, 1\]'),
            ({'scales': (4.0, 0.0)}, 'scales must be a non-empty sequence of finite numbers > 0'),
            ({'sample_counts': (None, 0)}, r'sample_counts must be .* of None \(all\) or ints')]:
        with pytest.raises(TPProMPError, match=f'calibrate_observation: {message}'):
            calibrate_observation(model, train, fit, **argument)


def test_logsumexp_is_scipys():
    from scipy.special import logsumexp as reference
    a = np.random.default_rng(0).normal(0.0, 300.0, (3, 41))  # spans far beyond exp's range
    for axis in (None, 0, 1):
        assert np.allclose(logsumexp(a, axis), reference(a, axis=axis), rtol=1e-14, atol=0)
    assert isinstance(float(logsumexp(a[0])), float)


@pytest.mark.parametrize('frames, n_components', [('objects', 1), ('all', 1), ('objects', 2)])
def test_the_fast_likelihood_is_the_reference_one(reaches, frames, n_components):
    train, test = reaches
    fitted = TPProMP.fit(train, n_components=n_components, frames=frames)
    for fraction in (0.0, 0.2, 0.5, 1.0):  # 1.0: durations raised to the last time
        times, states = observed_part(test, fraction)
        keep = np.unique(np.linspace(0, len(times) - 1, 16).astype(int))  # 1 to 16 samples
        times, states = times[keep], states[keep]
        grid, _ = duration_grid(fitted, times[-1])
        phases = times[None] / grid[:, None]
        reference = joint_log_likelihood(fitted, test.frames, phases, states)
        fast = fused_log_likelihood(fitted, test.frames, phases, states)
        assert fast.shape == reference.shape == (n_components, len(grid))
        assert np.allclose(fast, reference, rtol=1e-9, atol=1e-9)
        terms = duration_terms(fitted, test.frames, times, states)
        assert np.array_equal(terms[0], grid) and np.allclose(terms[2], reference, rtol=1e-9)
        # the latest sample's, from the same bordered matrices (eq. O4)
        latest = joint_log_likelihood(fitted, test.frames, phases[:, -1:], states[-1:])
        assert np.allclose(terms[3], latest, rtol=1e-9, atol=1e-9)


def test_the_duration_prior_is_given_that_the_motion_has_lasted_so_far(model):
    # the prior alone (rate 0): log-normal, its median the grid's middle, 0.3 sd a step
    prior, log_prior = duration_grid(model, 1e-3)
    median, sd = prior[N_DURATIONS // 2], np.log(prior[1] / prior[0]) / 0.3
    assert median_duration(prior, log_prior) == pytest.approx(median, rel=1e-9)
    # lasted as long as the median: given T >= it, the median is the prior's 75th percentile
    # (u = 0.674), to the grid's resolution (steps of 0.15 sd, the first one's cell half below
    # it: 0.05 sd short); the shorter durations raised to it gave the motion phase 1 while it
    # went on
    grid, log_mass = duration_grid(model, median)
    assert grid[0] == pytest.approx(median, rel=1e-12) and np.all(np.diff(grid) > 0)
    assert np.exp(log_mass).sum() == pytest.approx(1.0, rel=1e-12)
    assert median_duration(grid, log_mass) == pytest.approx(median * np.exp(0.674 * sd),
                                                            rel=0.1 * sd)
    # far past the prior (+5 sd): just above what it has lasted, over one sd of the grid
    lasted = median * np.exp(5 * sd)
    grid, log_mass = duration_grid(model, lasted)
    assert grid[0] == pytest.approx(lasted, rel=1e-12)
    assert grid[-1] == pytest.approx(lasted * np.exp(sd), rel=1e-9)
    # the truncated normal past u = 5: its median ln 2 / 5.1 sd further, as an exponential's
    assert median_duration(grid, log_mass) == pytest.approx(lasted * np.exp(0.136 * sd),
                                                            rel=0.1 * sd)
    # observed: the phase nears 1 as the motion outlasts the prior, never reaches it before
    stalled = np.tile(model.predict({f: RigidTransform() for f in model.object_names},
                                    np.ones(1))[0], (2, 1))
    for t_last in (median, lasted):
        seen = model.observe({f: RigidTransform() for f in model.object_names},
                             [0.0, t_last], stalled, trust=None)
        assert 0.8 < seen.phase < 1.0


def test_the_duration_is_the_posterior_median_not_its_mode(model):
    # masses 0.1, 0.3, 0.2, 0.4: the mode is 4 s, the median 3 s (halfway through each one's
    # own mass 0.05, 0.25, 0.5, 0.8)
    grid, mass = np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.1, 0.3, 0.2, 0.4])

    def median_is(log_mass, expected, durations=grid):
        return np.isclose(median_duration(durations, log_mass), expected, rtol=1e-9, atol=0)
    assert median_is(np.log(mass), 3.0)
    assert median_is(np.log(mass) - 5e3, 3.0)  # far below exp's range
    # between the grid's durations: masses 0.5, 0.3, 0.2 at 1, 2, 4 s, halfway through each
    # one's own 0.25, 0.65, 0.9: half the mass 5 / 8 of the way from 1 to 2 s in log T
    assert median_is(np.log([0.5, 0.3, 0.2]), 2**0.625, np.array([1.0, 2.0, 4.0]))
    # through duration_estimate (one component): the tempered posterior p(T) p(y | T)^rate
    log_prior, loglik = np.log(np.full(4, 0.25)), np.log(mass)[None]

    def estimate_is(log_likelihood, expected, **rate):
        T = duration_estimate(model, grid, log_prior, log_likelihood, **rate)[0]
        return np.isclose(T, expected, rtol=1e-9, atol=0)
    assert estimate_is(loglik, 3.0)  # uncalibrated: rate 1
    assert estimate_is(40 * loglik, 3.0, rate=1 / 40)
    assert estimate_is(loglik, 6**0.5, rate=0.0)  # the prior's: halfway from 2 to 3 s in log T
    assert DURATION_RATES[0] == 0.0 and np.all(np.diff(DURATION_RATES) > 0)  # simplest first


def turning(demo, sign=1):
    """Return the demo with a quaternion turning sign * 0.6 rad about z along it (7-D)."""
    angle = 0.6 * sign * demo.phase[:, None]
    q = np.hstack([np.zeros((len(angle), 2)), np.sin(angle / 2), np.cos(angle / 2)])
    return Demo(demo.times, np.hstack([demo.states, q]), demo.frames, demo.name)


def test_conditioning_on_the_samples_is_conditioning_on_their_via_points(reaches):
    train, test = reaches
    for model, seen in ((TPProMP.fit(train), test),
                        (TPProMP.fit([turning(d) for d in train]), turning(test))):
        times, states = observed_part(seen, 0.4)
        phases = times / seen.duration
        std, q_std = observation_noise(model, 4.0)
        seven = model.dim == 7
        vias = [ViaPoint(float(z), s[:3], std=std, orientation=s[3:] if seven else None,
                         orientation_std=q_std if seven else None)
                for z, s in zip(phases, states)]
        fast = conditioned_on(model, seen.frames, phases, states, Trust(4.0, False),
                              seen.duration, model.mixture_weights)
        reference = model.condition(seen.frames, vias)
        for c, r in zip(fast.components, reference.components):
            assert np.allclose(c.mean, r.mean, rtol=1e-12, atol=1e-12)
            assert np.allclose(c.cov, r.cov, rtol=1e-12, atol=1e-15)
        if seven:  # a 7-D model given positions alone: their via-points alone
            fast = conditioned_on(model, seen.frames, phases, states[:, :3], Trust(4.0, False),
                                  seen.duration, model.mixture_weights)
            reference = model.condition(seen.frames, [ViaPoint(v.phase, v.position, std=std)
                                                      for v in vias])
            for c, r in zip(fast.components, reference.components):
                assert np.allclose(c.mean, r.mean, rtol=1e-12, atol=1e-12)
                assert np.allclose(c.cov, r.cov, rtol=1e-12, atol=1e-15)
            with_q, without = (model.observe(seen.frames, times, y)
                               for y in (states, states[:, :3]))
            assert (with_q.phase, with_q.duration) == (without.phase, without.duration)
            assert not np.allclose(with_q.model.components[0].mean,
                                   without.model.components[0].mean, atol=1e-6)


def test_the_last_sample_alone_is_its_one_via_point(reaches, model):
    _, test = reaches
    times, states = observed_part(test, 0.4)
    phases = times / test.duration
    std, _ = observation_noise(model, 16.0)
    last = conditioned_on(model, test.frames, phases, states, Trust(16.0, False, 1),
                          test.duration, model.mixture_weights)
    reference = model.condition(test.frames, [ViaPoint(float(phases[-1]), states[-1], std=std)])
    every = conditioned_on(model, test.frames, phases, states, Trust(16.0, False),
                           test.duration, model.mixture_weights)
    for c, r, e in zip(last.components, reference.components, every.components):
        assert np.allclose(c.mean, r.mean, rtol=1e-12, atol=1e-12)
        assert np.allclose(c.cov, r.cov, rtol=1e-12, atol=1e-15)
        assert not np.allclose(c.mean, e.mean, atol=1e-6)  # all samples: another update
    assert Trust(16.0, False, 1).label() == 's=16, last 1' and SAMPLE_COUNTS[-1] is None
    # the summary counts the samples conditioned on, not those read
    none = conditioned_on(model, test.frames, phases, states, None, test.duration,
                          model.mixture_weights)
    assert len(states) > 2
    assert [m.summary['observed'] for m in (last, every, none)] == [1, len(states), 0]


def test_the_end_kept_update_is_the_projected_one(reaches, model):
    # eq. O2 with dense matrices: P = I - Sigma_w H_e^T (H_e Sigma_w H_e^T)^-1 H_e,
    # mu_w' = mu_w + P (mu_plain - mu_w), Sigma_w' = Sigma_w - P Y^T Y P^T
    _, test = reaches
    times, states = observed_part(test, 0.4)
    phases = times / test.duration
    covs = np.broadcast_to(np.eye(3) * 1e-4, (len(phases), 3, 3))
    plains, _ = model.state_updates(test.frames, phases, states, covs)
    for promp, plain in zip(model.components, plains):
        kept = end_kept(promp, plain)
        H_e = np.kron(np.eye(promp.n_dims), promp.basis(np.ones(1)))  # (M, p)
        cov = promp.cov
        P = np.eye(len(cov)) - cov @ H_e.T @ np.linalg.solve(H_e @ cov @ H_e.T, H_e)
        assert np.allclose(kept.mean, promp.mean + P @ (plain.mean - promp.mean),
                           rtol=1e-9, atol=1e-12)
        reference = P @ plain.rows.T @ plain.rows @ P.T
        assert np.allclose(kept.rows.T @ kept.rows, reference,
                           rtol=1e-9, atol=1e-9 * np.abs(reference).max())
        assert kept.log_evidence == plain.log_evidence
        # its gain made once per mode (ProMP.end_gain), read again at every update
        assert promp.end_gain is promp.end_gain
        assert np.array_equal(end_kept(promp, plain).rows, kept.rows)


def test_conditioning_improves_the_rest_and_keeping_the_end_keeps_it(reaches, model):
    _, test = reaches
    truth = states_at(test, Z)
    times, states = observed_part(test, 0.4)
    static = model.predict(test.frames, Z)
    kept = model.observe(test.frames, times, states, duration=2.6, trust=Trust(1.0, True))
    mean, cov = kept.model.predict(test.frames, Z)
    assert np.allclose(mean[-1], static[0][-1], atol=1e-9)  # eq. O2: H_e mu_w' = H_e mu_w
    assert np.allclose(cov[-1], static[1][-1], atol=1e-12)
    rest_static, _ = errors_after(static[0], truth, 0.4, Z)
    rest_kept, _ = errors_after(mean, truth, 0.4, Z)
    assert rest_kept < 0.85 * rest_static


def test_calibrated_trust_keeps_the_end_on_a_held_out_demo(reaches, model, tmp_path):
    train, test = reaches
    calibrated = calibrate_observation(model, train)
    table = calibrated.summary[TRUST_KEY]
    assert len(table['trust']) == len(table['fractions']) == 3
    # one choice on the cases of every fraction; 1 + 2 x 8 x 2 candidates, the static last
    assert table['trust'][0] == table['trust'][1] == table['trust'][2]
    assert len(table['candidates']) == 1 + len(SAMPLE_COUNTS) * 16 + 1
    assert table['mode_evidence'] == 'all'  # one mode: nothing to recognise
    truth = states_at(test, Z)
    times, states = observed_part(test, 0.3)
    seen = calibrated.observe(test.frames, times, states)
    rest, end = errors_after(seen.model.predict(test.frames, Z)[0], truth, 0.3, Z)
    rest_static, end_static = errors_after(model.predict(test.frames, Z)[0], truth, 0.3, Z)
    assert end <= end_static + 1e-9 and rest <= rest_static
    # the choice survives the model file
    loaded = load_model(save_model(calibrated, tmp_path / 'm.npz'), TPProMP)
    again = loaded.observe(test.frames, times, states)
    assert again.trust == seen.trust and again.duration == seen.duration


def test_an_end_is_kept_only_if_it_is_at_every_fraction():
    static = np.array([0.010, 0.020, 0.030, 0.040])  # end errors (m) of 4 held-out demos
    better, worse = static - [0.002, 0.003, 0.002, 0.003], static + [0.004, 0.006, 0.004, 0.006]
    # candidates: as static (an end-keeping update), better at 10 %, better then worse
    end = np.array([np.column_stack([static, better, better, static]),
                    np.column_stack([static, better, worse, static])])  # (F, N, J + 1)
    assert keeps_end(end[:1]).tolist() == [True, True, True]  # one fraction: all kept
    assert keeps_end(end).tolist() == [True, True, False]
    # within the margin: mean 0.5 mm better, paired SE 0.87 mm; 0.75 SE is 0.65 mm
    noisy = np.column_stack([static, static + [-0.002, 0.001, -0.002, 0.001], static])
    assert keeps_end(noisy[None]).tolist() == [True, False]


def test_a_plain_update_keeps_the_end_only_if_it_does_at_every_sample_count():
    candidates = [None, Trust(16.0, True, 1), Trust(16.0, False, 1), Trust(4.0, False, 1),
                  Trust(16.0, True), Trust(16.0, False), Trust(4.0, False)]
    kept = np.array([True, True, True, True, True, False, True])
    # s=16 plain moved the goal with all samples: with the last one alone it is chance too
    assert plain_keeps_end(candidates, kept).tolist() == [
        True, True, False, True, True, False, True]
    kept[3] = False  # s=4 plain, last sample: its all-samples twin goes as well
    assert plain_keeps_end(candidates, kept).tolist() == [
        True, True, False, False, True, False, False]


def test_a_mixture_recognises_the_mode_being_executed():
    rng = np.random.default_rng(7)
    train = [reach(rng, 2.0 + 0.2 * i, side=side, name=f'demo_{i}_{side}')
             for i in range(4) for side in (-0.15, 0.15)]
    mixture = TPProMP.fit(train, n_components=2)
    labels = mixture.train_labels.reshape(4, 2)  # demo i, side
    assert (labels == labels[0]).all() and labels[0, 0] != labels[0, 1]  # one mode per side
    for k, side in enumerate((-0.15, 0.15)):
        test = reach(rng, 2.3, side=side, name='test')
        seen = mixture.observe(test.frames, *observed_part(test, 0.3))
        assert seen.mode_weights[labels[0, k]] > 0.95
        assert np.allclose(seen.model.mixture_weights, seen.mode_weights)


@pytest.fixture(scope='module')
def turns():
    """
    Two modes 2 cm apart that turn the gripper opposite ways, and a test placed like one.

    (mixture, labels (demo i, turn -1 / +1), test): the test turns like +1, sits like -1.
    """
    rng = np.random.default_rng(3)
    train = [turning(reach(rng, 2.0 + 0.2 * i, side=0.01 * sign, name=f'demo_{i}_{sign}'), sign)
             for i in range(4) for sign in (-1, 1)]
    mixture = TPProMP.fit(train, n_components=2)
    labels = mixture.train_labels.reshape(4, 2)
    assert (labels == labels[0]).all() and labels[0, 0] != labels[0, 1]  # one mode per turn
    return mixture, labels, turning(reach(rng, 2.3, side=-0.015, name='test'), 1)


@pytest.mark.parametrize('which', ['reaches', 'turns'])
def test_the_calibrations_plan_predicts_what_the_conditioned_model_does(which, request):
    """PredictionPlan.updated of observation_updates: conditioned_on(...).predict to rounding."""
    if which == 'reaches':  # 3-D, one mode
        model, test = request.getfixturevalue('model'), request.getfixturevalue('reaches')[1]
    else:  # 7-D, two modes
        model, _, test = request.getfixturevalue('turns')
    times, states = observed_part(test, 0.4)
    phases, weights = times / test.duration, np.array([0.3, 0.7])[:model.n_components]
    weights = weights / weights.sum()
    plan = model.at_phases(ERROR_PHASES)
    for trust in (None, Trust(16.0, True, 1), Trust(1.0, False, None), Trust(256.0, True, None)):
        expected = conditioned_on(model, test.frames, phases, states, trust, 3.0, weights)
        got = plan.updated(observation_updates(model, test.frames, phases, states, trust),
                           weights)
        assert np.array_equal(got.weights, expected.mixture_weights)
        for (mean, cov), (want_mean, want_cov) in zip(
                ((m.mean, m.cov) for m in got.predict_modes(test.frames)),
                ((m.mean, m.cov) for m in expected.predict_modes(test.frames, ERROR_PHASES))):
            np.testing.assert_allclose(mean, want_mean, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(cov, want_cov, rtol=1e-8, atol=1e-12)
        assert (got.conditioned, expected.summary['observed']) == (
            trust is not None, 0 if trust is None else min(trust.samples or 99, len(states)))


def test_a_7d_motions_nearest_mode_is_the_one_it_turns_like(turns):
    """By state, not by position."""
    mixture, labels, test = turns
    truth = states_at(test, Z)
    assert nearest_mode(mixture, test.frames, Z, truth) == labels[0, 1]
    # its positions alone are nearer the other mode
    assert nearest_mode(mixture, test.frames, Z, truth[:, :3]) == labels[0, 0]
    flipped = truth.copy()
    flipped[:, 3:] *= -1  # q and -q: one orientation
    assert nearest_mode(mixture, test.frames, Z, flipped) == labels[0, 1]


def test_a_7d_mixtures_latest_sample_weighs_its_modes_by_its_whole_state(turns):
    """Eq. O4: N(y_n; the mode's predicted state and covariance), position and orientation."""
    mixture, labels, test = turns
    times, states = observed_part(test, 0.5)
    grid, log_prior, _, latest = duration_terms(mixture, test.frames, times, states)
    z = np.minimum(times[-1] / grid, 1.0)
    order = np.argsort(-mixture.mixture_weights, kind='stable')
    for c, mode in zip(order, mixture.predict_modes(test.frames, z)):
        for g in range(len(grid)):
            y = states[-1].copy()
            if y[3:] @ mode.mean[g, 3:] < 0:
                y[3:] *= -1
            expected = multivariate_normal(mode.mean[g], mode.cov[g]).logpdf(y)
            assert latest[c, g] == pytest.approx(expected, rel=1e-9, abs=1e-9)
            y[3:] *= -1  # the other sign: the same orientation, the same density
            assert latest_state_log_likelihood(
                mixture, test.frames, z[g:g + 1], y)[c, 0] == pytest.approx(expected, rel=1e-9)
    # the position alone sides with the mode the test is placed like; its turn, with its own
    positions_only = duration_terms(mixture, test.frames, times, states[:, :3])[3]
    assert np.argmax(latest_mode_log_weights(mixture, log_prior, positions_only)) == labels[0, 0]
    weights = np.exp(latest_mode_log_weights(mixture, log_prior, latest))
    assert weights[labels[0, 1]] > 0.99


def test_a_7d_mixtures_duration_terms_make_no_latest_position_density(turns, monkeypatch):
    """The position's latest density is made only where it weighs the modes (eq. O4)."""
    import tp_promp_ros.core.observe as module
    mixture, _, test = turns
    times, states = observed_part(test, 0.5)
    asked = []

    def counted(*args, latest=False):
        asked.append(latest)
        return fused_log_likelihood(*args, latest=latest)

    monkeypatch.setattr(module, 'fused_log_likelihood', counted)
    for observed, expected in ((states, [False]), (states[:, :3], [True])):
        asked.clear()
        duration_terms(mixture, test.frames, times, observed)
        assert asked == expected


def test_the_static_end_moves_every_modes_end_and_not_its_path():
    rng = np.random.default_rng(7)
    train = [reach(rng, 2.0 + 0.3 * i, side=side, name=f'demo_{i}_{side}')
             for i in range(3) for side in (-0.15, 0.15)]
    mixture = TPProMP.fit(train, n_components=2)
    test = reach(rng, 2.3, side=0.15, name='test')
    # the modes' ends differ by a mm in this scene (1.4), the paths by 0.3 m sideways
    ends = [m.mean[-1, :3] for m in mixture.predict_modes(test.frames, Z)]
    assert 1e-3 < np.linalg.norm(ends[0] - ends[1]) < 2e-3
    moved = static_end(mixture, test.frames)
    static = mixture.predict(test.frames, Z)[0]
    for before, after in zip(mixture.predict_modes(test.frames, Z),
                             moved.predict_modes(test.frames, Z)):
        # eq. O4: the fused end is the static one, to rounding; the path moves only within
        # the last basis widths (0.05), the covariances not at all
        assert np.allclose(after.mean[-1], static[-1], rtol=0, atol=1e-12)
        assert np.abs(after.mean[Z <= 0.6] - before.mean[Z <= 0.6]).max() < 1e-9
        assert np.allclose(after.cov, before.cov, rtol=0, atol=1e-15)
    # the most probable mode is the static prediction: unchanged
    assert np.array_equal(moved.components[mixture.best_component].mean,
                          mixture.components[mixture.best_component].mean)
    # observed with the static end, the other mode recognised: the static end, its own path
    other = 1 - mixture.best_component
    seen = mixture.observe(test.frames, *observed_part(test, 0.3), trust=None)
    assert np.argmax(seen.mode_weights) == other
    stored = {'fractions': [0.3], 'trust': [None], 'mode_end': 'static'}
    as_static = with_summary(mixture, **{TRUST_KEY: stored})
    kept = as_static.observe(test.frames, *observed_part(test, 0.3))
    own, end = (s.model.predict(test.frames, Z)[0] for s in (seen, kept))
    assert np.allclose(end[-1], static[-1], rtol=0, atol=1e-12)
    assert np.linalg.norm(own[-1] - static[-1]) > 1e-3
    assert np.abs(end[Z <= 0.6] - own[Z <= 0.6]).max() < 1e-9
    # the ended model made once for the scene (as the node does per motion): the same result
    ended = modes_ended(as_static, test.frames)
    assert modes_ended(mixture, test.frames) is mixture  # 'own' (not calibrated): no change
    again = as_static.observe(test.frames, *observed_part(test, 0.3), ended=ended)
    assert np.array_equal(again.model.predict(test.frames, Z)[0], end)
    given = as_static.observe(test.frames, *observed_part(test, 0.3), ended=mixture)
    assert np.array_equal(given.model.predict(test.frames, Z)[0], own)  # used as given
    # calibrated: one of MODE_ENDS for a mixture, a mode's own for one component
    assert calibrate_observation(mixture, train).summary[TRUST_KEY]['mode_end'] in MODE_ENDS
    assert calibrate_observation(TPProMP.fit(train), train).summary[TRUST_KEY]['mode_end'] == 'own'


def test_the_modes_keep_their_own_ends_only_where_the_demos_show_them_clearly_apart(
        monkeypatch):
    import tp_promp_ros.core.observe as module

    def calibrated_end(seed, end):
        rng = np.random.default_rng(seed)
        train = [reach(rng, 2.0 + 0.3 * i, side=side, name=f'demo_{i}_{side}', end=end * side)
                 for i in range(3) for side in (-0.15, 0.15)]
        mixture = TPProMP.fit(train, n_components=2)
        return calibrate_observation(mixture, train).summary[TRUST_KEY]['mode_end']

    # both modes end at object b (their ends 1 - 2 mm apart by chance): the static end, where
    # MARGIN's 0.75 paired standard errors would take each mode's own on these demos
    assert calibrated_end(2, 0.0) == 'static'
    monkeypatch.setattr(module, 'MODE_END_MARGIN', module.MARGIN)
    assert calibrated_end(2, 0.0) == 'own'
    monkeypatch.undo()
    # the modes end 0.3 m apart: each its own (eq. O4)
    assert calibrated_end(2, 1.0) == 'own'


def test_the_latest_sample_weighs_the_modes_when_calibrated_so(tmp_path):
    # 4 demos a side: of 3, a mode fit from 2 (one held out) ranks the first 10 % of a held-out
    # motion by all its samples confidently wrong in most draws, and the latest sample is kept
    rng = np.random.default_rng(6)
    train = [reach(rng, 2.0 + 0.3 * i, side=side, name=f'demo_{i}_{side}')
             for i in range(4) for side in (-0.15, 0.15)]
    mixture = TPProMP.fit(train, n_components=2)
    left, right = (int(mixture.train_labels[k]) for k in (0, 1))
    # a motion that starts as the left arc and is on the right one at its latest sample
    a, b = reach(rng, 2.3, side=-0.15), reach(rng, 2.3, side=0.15)
    times, states = observed_part(a, 0.5)
    states = np.vstack([states[:-1], b.states[len(times) - 1]])
    everything = mixture.observe(a.frames, times, states)
    assert everything.mode_weights[left] > 0.99
    # eq. O4: the mode weights of the latest sample, as if it were the whole observation
    _, log_prior, _, latest_loglik = duration_terms(mixture, a.frames, times, states)
    latest = np.exp(latest_mode_log_weights(mixture, log_prior, latest_loglik))
    assert latest[right] > 0.99
    assert np.allclose(latest, mixture.observe(a.frames, times[-1:], states[-1:]).mode_weights,
                       rtol=0, atol=1e-12)
    # both recognise the modes of these demos: the simplest evidence (all samples) is kept
    calibrated = calibrate_observation(mixture, train)
    table = calibrated.summary[TRUST_KEY]
    assert table['mode_evidence'] == MODE_EVIDENCE[0] and max(table['mode_log_loss']) < 0.1
    # a model calibrated to the latest sample weighs the modes by it, also from its file
    as_latest = with_summary(calibrated, **{TRUST_KEY: {**table, 'mode_evidence': 'latest'}})
    loaded = load_model(save_model(as_latest, tmp_path / 'm.npz'), TPProMP)
    seen = loaded.observe(a.frames, times, states)
    assert np.allclose(seen.mode_weights, latest, rtol=0, atol=1e-12)
    assert np.allclose(seen.model.mixture_weights, latest)


def test_bad_observations_are_refused(model, reaches):
    frames = reaches[1].frames
    good, t = np.zeros((3, 3)), [0.0, 0.1, 0.2]
    unit = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    seven = TPProMP.fit([turning(d) for d in reaches[0]])
    for fitted, times, states, message in [
            (model, [0.0, 0.1], good, r'expected times \(n,\) and states \(n, 3\) or \(n, 7\)'),
            (model, t, np.zeros((3, 4)), r'got \(3,\) and \(3, 4\)'),
            (model, [0.0, np.nan, 0.2], good, 'times not finite at sample 1'),
            (model, t, [[0, 0, 0], [0, 0, 0], [0, np.inf, 0]], 'states not finite at sample 2'),
            (model, [0.2, 0.1, 0.3], good, r'non-decreasing and >= 0; got 0.1 s at sample 1 '
                                           r'after 0.2 s'),
            (model, [-0.1, 0.1, 0.3], good, 'got -0.1 s at sample 0'),
            (model, [0.0, 1.0, 86400.5], good, r'times must be within 86400 s of the motion '
                                               r'start \(the longest demo duration\); got '
                                               r'86400.5 s'),
            (model, t, good + [0.0, 2e6, 0.0], r'states: 2e\+06 m lies outside the accepted'),
            (seven, t, np.hstack([good, unit * [[1], [0], [1]]]),
             r'quaternion at sample 1 has norm 0, expected 1 \(x, y, z, w\)'),
            (seven, t, np.hstack([good, unit * 1e200]), 'quaternion at sample 0 has norm inf')]:
        with pytest.raises(TPProMPError, match=f'observe: .*{message}'):
            fitted.observe(frames, times, states)
    for duration in (0.5, 0.0, np.nan, '2', np.inf, 86401.0):
        with pytest.raises(TPProMPError, match=r'duration must be a number of seconds in '
                                               r'\(0, 86400\] and at least the last time 1 s, '
                                               r'got'):
            model.observe(frames, [0.0, 0.5, 1.0], good, duration=duration)
    for trust, message in [('none', "trust must be 'calibrated', None"),
                           (1.0, "trust must be 'calibrated'")]:
        with pytest.raises(TPProMPError, match=message):
            model.observe(frames, t, good, trust=trust)
    for scale, samples, message in [(-1.0, None, 'scale must be a finite number > 0'),
                                    (np.nan, None, 'scale must be'),
                                    (16.0, 0, 'samples must be None'),
                                    (16.0, -3, 'samples must be None')]:
        with pytest.raises(TPProMPError, match=f'Trust: {message}'):
            Trust(scale, True, samples)
    # finite, but s R sigma^2 overflows: the update went silently NaN (3-D) or failed vaguely
    for scale in (1e308, 9e307):
        with pytest.raises(TPProMPError, match=r'^observe: trust scale [19]e\+30[78] makes the '
                                               r'observation noise \(s R sigma\^2\) overflow; '
                                               r'the calibration tries 1 to 16384$'):
            model.observe(frames, t, good, trust=Trust(scale, True, None))
    weak = model.observe(frames, t, good, trust=Trust(1e307, True, None))
    assert np.isfinite(weak.model.predict(frames, Z)[0]).all()  # one that does not overflow
    # the motion's first sample alone: phase 0, the prior's duration
    start = model.observe(frames, [0.0], reaches[1].states[:1])
    assert start.phase == 0.0 and 1.6 < start.duration < 3.2


def test_object_poses_that_are_no_mapping_are_refused_naming_them(model, reaches):
    _, test = reaches
    times, states = observed_part(test, 0.3)
    for poses in (None, [('a', 1), ('b', 2)], 'ab', 1.0):
        with pytest.raises(FrameError, match=r'^observe: object poses: expected a dict object '
                                             r'name -> RigidTransform, got '):
            model.observe(poses, times, states)
    # any mapping is read (as a dict, which the log-likelihood reads later)
    seen = model.observe(MappingProxyType(dict(test.frames)), times, states)
    assert seen.duration == model.observe(test.frames, times, states).duration
    assert np.isfinite(seen.log_likelihood)


def test_times_and_states_that_are_no_real_numbers_are_refused_naming_them(model, reaches):
    _, test = reaches
    times, states = observed_part(test, 0.3)
    n = len(times)
    for what, bad_times, bad_states in [
            ('times', ['a'] * n, states),  # was a builtins ValueError
            ('times', times + 1j, states),  # was cast to real, the imaginary part dropped
            ('times', times > 0, states),  # True is no second
            ('times', (1e9 * times).astype('timedelta64[ns]'), states),  # would be 1e9 s
            ('states', times, [[0.0, 0.0, 0.0]] * (n - 1) + [[0.0, 0.0]]),  # ragged
            ('states', times, states + 1j),
            ('states', times, states > 0)]:
        with pytest.raises(TPProMPError, match=f'^observe: {what}: expected real numbers, got '):
            model.observe(test.frames, bad_times, bad_states)
    # numbers written as text are numbers, as phases are (demos.check_phases)
    assert model.observe(test.frames, [str(v) for v in times], states).duration == (
        model.observe(test.frames, times, states).duration)


def test_times_of_more_than_one_dimension_are_refused(model, reaches):
    _, test = reaches
    times, states = observed_part(test, 0.3)
    times, states = times[:6], states[:6]
    # (3, 2) times were flattened and paired with 6 states, (6, 1) ones taken as (6,)
    for bad in (times.reshape(3, 2), times[:, None]):
        with pytest.raises(TPProMPError, match=r'expected times \(n,\) and states \(n, 3\) or '
                                               r'\(n, 7\) with n >= 1, got '
                                               + re.escape(str(bad.shape))):
            model.observe(test.frames, bad, states)
    # one sample's time may be a number
    assert model.observe(test.frames, 0.0, states[:1]).phase == 0.0


def test_a_stream_timed_from_before_its_first_sample_is_kept_no_denser_than_the_demos(
        reaches, model):
    _, test = reaches
    # 0.3 s at 60 Hz from 1 s on (as the node times its samples from the model's onset):
    # at the demos' 20 Hz that span holds 7 samples, every third one
    times = 1.0 + np.arange(19) / 60.0
    states = states_at(test, times / test.duration)
    seen = model.observe(test.frames, times, states, trust=None)
    assert np.array_equal(seen.phases, model.observe(
        test.frames, times[::3], states[::3], trust=None).phases)
    assert len(seen.phases) == 7  # was 16: round(1.3 s / 0.05 s) + 1 capped, 53 Hz


def test_a_period_too_short_to_divide_by_keeps_at_most_observed(reaches, model):
    _, test = reaches
    times, states = observed_part(test, 0.5)
    # a span over a period of 1e-320 s overflowed to inf, and round(inf) raised a builtins
    # OverflowError
    tiny = model.replaced(model.components, summary={**model.summary, 'sample_period_s': 1e-320})
    seen = tiny.observe(test.frames, times, states)
    assert len(seen.phases) == min(len(times), MAX_OBSERVED)
    assert np.isfinite(seen.model.predict(test.frames, Z)[0]).all()


def test_an_ended_model_not_of_the_model_is_refused(reaches, model):
    train, test = reaches
    times, states = observed_part(test, 0.3)
    seven = TPProMP.fit([turning(d) for d in train])
    two = TPProMP.fit(train, n_components=2)
    # 'x' raised a builtins AttributeError, the mixture an error about mixture weights; the
    # 7-D model and the one of other frames were conditioned and returned as the observation's
    for ended in ('x', seven, two, TPProMP.fit(train, frames='all')):
        with pytest.raises(TPProMPError, match=r'^observe: ended must be modes_ended\(model, '
                                               r'object_poses\): a model of its frames, state '
                                               r'dimension, basis and components, got '):
            model.observe(test.frames, times, states, ended=ended)
    # its own, made once for the scene, is used as it is
    seen = two.observe(test.frames, times, states, ended=modes_ended(two, test.frames))
    assert np.array_equal(seen.model.components[0].mean,
                          two.observe(test.frames, times, states).model.components[0].mean)
