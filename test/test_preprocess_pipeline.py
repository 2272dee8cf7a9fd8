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

"""The preprocessing pipeline: raw recordings -> training demos + report."""

from dataclasses import replace
import itertools
import json

import numpy as np
import pytest

from tp_promp_ros.core import TPProMP
from tp_promp_ros.core.errors import DemoError, TPProMPError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.preprocess import PAPER_DT, Pipeline, PreprocessError, RawDemo
from tp_promp_ros.datasets.recordings import raw_pick_and_place
from tp_promp_ros.datasets.synthetic import DEFAULT_CONFIG

RATE = DEFAULT_CONFIG.rate_hz


def with_changes(raw, name, times=None, states=None, objects=None):
    return RawDemo(raw.times if times is None else times, raw.states if states is None else states,
                   raw.objects if objects is None else objects, name)


@pytest.fixture(scope='module')
def scenario():
    """
    Build 10 clean recordings plus 4 bad ones.

    The clean ones have 2 glitches each and objects as 5 tracked parts, 1 of them occluded.
    """
    recs = raw_pick_and_place(10, seed=11, n_glitches=2, n_parts=5, n_occluded=1,
                              config=replace(DEFAULT_CONFIG, warp=0.3))
    base = recs[3].raw
    still = with_changes(base, 'still', states=np.repeat(base.states[:1], len(base.times), axis=0)
                         + np.random.default_rng(0).normal(0.0, 0.001, base.states.shape))
    hidden_parts = base.objects['object_a'].copy()
    hidden_parts[:3] = np.nan
    hidden = with_changes(base, 'hidden', objects={**base.objects, 'object_a': hidden_parts})
    far = with_changes(recs[4].raw, 'far', states=recs[4].raw.states + [0.0, 0.12, 0.0])
    slow = with_changes(recs[6].raw, 'slow', times=recs[6].raw.times * 3.2)     # a 10 s motion
    raws = [r.raw for r in recs] + [still, hidden, far, slow]
    return recs, raws, Pipeline().run(raws)


def test_report_says_what_happened_to_each_recording(scenario):
    recs, raws, result = scenario
    report = result.report
    assert [r.name for r in report.rows] == [r.name for r in raws]
    stages = {r.name: r.stage for r in report.rows if not r.kept}
    assert stages == {
        'still': 'segmentation',
        'hidden': 'object pose',
        'far': 'outliers',
        'slow': 'alignment',
    }
    reasons = {r.name: r.reason for r in report.rows}
    assert 'no motion' in reasons['still']
    visible = np.all(np.isfinite(raws[11].objects['object_a']), axis=1).sum()
    assert (
        f"field \"objects['object_a']\": only {visible} of 5 tracked parts visible"
        in reasons['hidden']
    )
    assert 'sigma from the mean' in reasons['far']
    assert 'cannot be aligned onto the reference' in reasons['slow']
    # and onto which the others went: chosen again without it, the one the table names
    assert reasons['slow'].endswith(f'; the others were aligned onto {report.reference!r}')
    assert report.kept == [f'rec_{k}' for k in range(10)] and len(result.demos) == 10
    assert report.templates == {'object_a': 'rec_0', 'object_b': 'rec_0'}


def test_report_durations_glitches_and_costs(scenario):
    recs, raws, result = scenario
    rows = {r.name: r for r in result.report.rows}
    ref = rows[result.report.reference]
    assert ref.reference and ref.alignment_cost == 0.0
    assert sum(r.reference for r in rows.values()) == 1
    motion = [rows[r.raw.name].motion_duration for r in recs]
    median = sorted(motion)[len(motion) // 2 - 1:len(motion) // 2 + 1]
    assert median[0] <= ref.motion_duration <= median[1]          # the median-duration demo
    for rec, demo in zip(recs, result.demos):
        row = rows[rec.raw.name]
        assert row.raw_duration == pytest.approx(rec.raw.duration)
        planted = (rec.truth.stop - 1 - rec.truth.onset) / RATE
        # Each boundary at most a few samples inside the planted motion: with warp 0.3 a motion may
        # leave its rest at 40 % of its nominal pace, and its minimum-jerk onset then stays within
        # the 1 mm noise for several samples; in space the crop is tight, the demo starts and ends
        # at the planted rest poses.
        assert -10 / RATE <= row.motion_duration - planted <= 2 / RATE
        for end, planted_pose in ((0, rec.truth.onset), (-1, rec.truth.stop - 1)):
            assert np.linalg.norm(demo.states[end] - rec.truth.clean[planted_pose]) < 0.005
        # every planted glitch repaired and reported: its sample, time and how far it moved (the
        # 5 cm kick undone, to within the 1 mm noise of the samples it is interpolated from)
        assert [g.sample for g in row.repairs] == rec.truth.glitches.tolist() and row.glitches == 2
        assert [g.time for g in row.repairs] == rec.raw.times[rec.truth.glitches].tolist()
        assert all(abs(g.moved - 0.05) < 0.005 for g in row.repairs)
        assert row.final_duration == pytest.approx(result.demos[0].duration)
        assert 0.0 <= row.alignment_cost < 0.15  # m/s, against peak speeds of 0.25-0.7 m/s
    assert rows['still'].motion_duration is None and rows['slow'].final_duration is None


def test_training_set_shares_the_reference_timing_and_fits(scenario):
    recs, _, result = scenario
    ref_times = result.demos[0].times
    for d in result.demos:
        np.testing.assert_array_equal(d.times, ref_times)
        assert set(d.frames) == {'object_a', 'object_b'}
    # equal steps over the reference's whole motion: about 0.08 s, the span rounded to whole steps
    reference = next(r for r in result.report.rows if r.reference)
    assert ref_times[0] == 0.0 and ref_times[-1] == pytest.approx(
        reference.motion_duration, abs=1e-12
    )
    steps = len(ref_times) - 1
    assert steps == round(reference.motion_duration / PAPER_DT)
    np.testing.assert_allclose(np.diff(ref_times), reference.motion_duration / steps, atol=1e-12)
    model = TPProMP.fit(result.demos)
    errors = [
        np.linalg.norm(model.predict(d.frames, [0.0, 1.0])[0] - d.states[[0, -1]], axis=1)
        for d in result.demos
    ]
    assert np.mean(errors) < 0.02  # start and end in the training scenes, m


def test_poses_from_tracked_parts_are_the_true_poses_relative_to_the_template(scenario):
    # Parts are centred on the object origin and noise-free, the template is rec_0: eq. 1 gives
    # (R_k R_0^T, o_k) for recording k, where (R_k, o_k) is its true pose.
    recs, _, result = scenario
    for d, rec in zip(result.demos, recs):
        for frame in ('object_a', 'object_b'):
            true, first = rec.truth.frames[frame], recs[0].truth.frames[frame]
            np.testing.assert_allclose(d.frames[frame].A, true.A @ first.A.T, atol=1e-9)
            np.testing.assert_allclose(d.frames[frame].b, true.b, atol=1e-9)
    positions = Pipeline(position_only=('object_a',)).run([r.raw for r in recs])
    for d, rec in zip(positions.demos, recs):
        np.testing.assert_array_equal(d.frames['object_a'].A, np.eye(3))
        np.testing.assert_allclose(
            d.frames['object_a'].b, rec.truth.frames['object_a'].b, atol=1e-9
        )


def test_report_is_printable_and_machine_readable(scenario):
    _, raws, result = scenario
    rows = result.report.as_dicts()
    assert len(rows) == len(raws)
    assert set(rows[0]) == {
        'name',
        'source',
        'kept',
        'stage',
        'reason',
        'raw_duration_s',
        'motion_duration_s',
        'final_duration_s',
        'glitches',
        'repairs',
        'alignment_cost_mps',
        'reference',
        'merged',
        'cut_start_s',
        'cut_end_s',
    }
    assert [set(g) for g in rows[0]['repairs']] == [{'sample', 'time_s', 'moved_m'}] * 2
    far = next(r for r in rows if r['name'] == 'far')
    assert far['kept'] is False and far['stage'] == 'outliers' and far['final_duration_s'] is None
    json.dumps(rows)                                               # plain types only
    text = str(result.report)
    lines = text.splitlines()
    assert lines[0].split()[:3] == ['demo', 'kept', 'raw']
    assert len(lines) == 1 + len(raws) + 1 + 2  # header, rows, summary, 2 templates
    assert lines[1 + len(raws)] == (
        f"10 of 14 demos kept; alignment 'dtw' onto {result.report.reference!r}, "
        f'time step 0.08 s; outlier rounds: {result.report.outlier_rounds}'
    )
    still = next(line for line in lines if line.startswith('still'))
    assert still.split()[1] == 'no' and 'segmentation: demo' in still


def test_dtw_leaves_a_smaller_speed_mismatch_than_time_normalization(scenario):
    _, raws, result = scenario
    normalized = Pipeline(alignment='normalize').run(raws)
    cost = {name: [r.alignment_cost for r in res.report.rows if r.kept and not r.reference]
            for name, res in (('dtw', result), ('normalize', normalized))}
    assert np.mean(cost['dtw']) < 0.8 * np.mean(cost['normalize'])
    assert normalized.report.method == 'normalize'


def test_split_recording_orientation_states_and_position_only_frames():
    recs = raw_pick_and_place(3, seed=12, pause=(1.0, 1.0))
    first = recs[0]
    motion = first.truth.clean[first.truth.onset:first.truth.stop]
    rest = np.repeat(motion[-1:], 30, axis=0)
    there_and_back = np.vstack([np.repeat(motion[:1], 30, axis=0), motion, rest, motion[::-1],
                                np.repeat(motion[:1], 30, axis=0)])
    positions = there_and_back + np.random.default_rng(1).normal(0.0, 0.001, there_and_back.shape)
    session = RawDemo(np.arange(len(positions)) / RATE, positions, first.raw.objects, 'session')
    result = Pipeline(split=True, n_sigma=None).run([session] + [r.raw for r in recs[1:]])
    assert result.report.kept == ['session/0', 'session/1', 'rec_1/0', 'rec_2/0']
    assert {r.source for r in result.report.rows} == {'session', 'rec_1', 'rec_2'}

    # 7-D states: quaternions (x, y, z, w) stay unit through resampling and alignment.
    def turning(raw):  # 0.5 rad about x over the recording
        angle = np.linspace(0.0, 0.5, len(raw.times))
        quat = np.stack([np.sin(angle / 2), 0 * angle, 0 * angle, np.cos(angle / 2)], axis=1)
        return with_changes(raw, raw.name, states=np.hstack([raw.states, quat]))

    out = Pipeline(position_only=('object_b',)).run([turning(r.raw) for r in recs[1:]])
    assert out.report.notes == ['outlier removal skipped: 2 demo(s), it runs on at least 8']
    for d in out.demos:
        assert d.states.shape[1] == 7
        np.testing.assert_allclose(np.linalg.norm(d.states[:, 3:], axis=1), 1.0, atol=1e-12)
        np.testing.assert_array_equal(d.frames['object_b'].A, np.eye(3))


def test_too_few_demos_left_and_inconsistent_inputs():
    recs = raw_pick_and_place(3, seed=13)
    still = with_changes(
        recs[1].raw, 'still', states=np.repeat(recs[1].raw.states[:1], len(recs[1].raw.times), 0)
    )
    with pytest.raises(PreprocessError, match=r'kept 1 of 2 demo\(s\), need at least 2') as caught:
        Pipeline().run([recs[0].raw, still])
    assert caught.value.report.removed == ['still']
    assert 'still' in str(caught.value)                           # the table is in the message
    with pytest.raises(TPProMPError, match=r"names must be unique, repeated: \['rec_0'\]"):
        Pipeline().run([recs[0].raw, recs[0].raw])
    parts = with_changes(
        recs[2].raw, 'parts', objects={**recs[2].raw.objects, 'object_a': np.zeros((4, 3))}
    )
    with pytest.raises(
        TPProMPError, match="object 'object_a' is given as a pose in some recordings"
    ):
        Pipeline().run([r.raw for r in recs] + [parts])
    lacking = with_changes(
        recs[2].raw, 'lacking', objects={'object_a': recs[2].raw.objects['object_a']}
    )
    result = Pipeline().run([r.raw for r in recs] + [lacking])
    row = next(r for r in result.report.rows if r.name == 'lacking')
    assert row.stage == 'object pose' and row.reason == (
        "demo 'lacking', field 'objects': observes ['object_a'], where 3 of the 4 recordings "
        "observe ['object_a', 'object_b']"
    )
    with pytest.raises(DemoError, match=r"demo 'bad', field \"objects\['object_a'\]\""):
        RawDemo(recs[0].raw.times, recs[0].raw.states, {'object_a': np.zeros(3)}, 'bad')
    with pytest.raises(DemoError, match="demo 'empty', field 'objects'"):
        RawDemo(recs[0].raw.times, recs[0].raw.states, {}, 'empty')
    with pytest.raises(TPProMPError, match='alignment must be one of'):
        Pipeline(alignment='warp')
    with pytest.raises(TPProMPError, match='interpolation must be one of'):
        Pipeline(interpolation='nearest')


def test_no_recordings_is_a_named_error():
    with pytest.raises(PreprocessError, match='given no recordings, need at least 2') as caught:
        Pipeline().run([])
    assert caught.value.report.rows == []


def test_a_tie_between_object_sets_is_a_named_error_in_any_order():
    # 3 recordings see both objects, 3 only 'object_a': no order of them picks a half to drop
    raws = [r.raw for r in raw_pick_and_place(6, seed=13)]
    raws[3:] = [with_changes(r, r.name, objects={'object_a': r.objects['object_a']})
                for r in raws[3:]]
    for order in (raws, raws[::-1]):
        with pytest.raises(TPProMPError) as caught:
            Pipeline().run(order)
        assert str(caught.value) == (
            'pipeline: as many recordings (3) observe each of these sets of objects, so none is '
            "the one to keep: ['object_a'] in ['rec_3', 'rec_4', 'rec_5']; "
            "['object_a', 'object_b'] in ['rec_0', 'rec_1', 'rec_2']; give every recording "
            'the same objects, or leave out the odd ones'
        )


def minimum_jerk(name, duration, rate=12.5):
    """Build a recording of a 0.4 m minimum-jerk move lasting ``duration`` s, moving throughout."""
    t = np.arange(int(round(duration * rate)) + 1) / rate
    s = t / t[-1]
    x = np.c_[0.4 * (10 * s**3 - 15 * s**4 + 6 * s**5), 0.1 * np.sin(np.pi * s), 0.2 + 0.05 * s]
    return RawDemo(t, x, {'cup': RigidTransform(None, [0.4, 0.0, 0.2])}, name)


def demos_of(result):
    return {d.name: d for d in result.demos}


def test_which_demos_dtw_keeps_does_not_depend_on_their_order():
    # 10, 19, 20, 21 and 43 samples at 0.08 s: onto the median 'b' DTW joins neither 'S' nor
    # 'L'; 'L' needs the steeper slope (42 / 19 steps against 19 / 9) and goes, then 'a' and
    # 'b' tie for the median of the rest and 'a' joins all of them, 'S' included
    demos = [minimum_jerk(name, duration) for name, duration in
             (('S', 0.72), ('a', 1.44), ('b', 1.52), ('c', 1.6), ('L', 3.36))]
    aligned = demos_of(Pipeline(crop=False).run(demos))
    for order in itertools.permutations(demos):
        result = Pipeline(crop=False).run(order)
        assert sorted(result.report.kept) == ['S', 'a', 'b', 'c']
        assert result.report.reference == 'a'
        assert [(r.name, r.stage, r.reason) for r in result.report.rows if not r.kept] == [(
            'L', 'alignment',
            "demo 'L', field 'times': 43 samples (3.36 s) cannot be aligned onto the reference "
            "'b' (20 samples, 1.52 s): DTW slopes are limited to 0.5..2; the others were "
            "aligned onto 'a'",
        )]
        for name, demo in demos_of(result).items():
            np.testing.assert_array_equal(demo.states, aligned[name].states)


def quick_lift_after_a_pick(name, seed, n_quick):
    """
    Build a 10 Hz recording: a 2 s pick, a 1 s rest, then an 8 cm lift of ``n_quick`` samples.

    1 mm noise; the lift moves further than min_travel, so it is a motion however short.
    """
    def move(n, d):                       # n samples of a minimum-jerk move by d (m)
        s = np.linspace(0, 1, n + 1)[1:]
        return (10 * s**3 - 15 * s**4 + 6 * s**5)[:, None] * np.asarray(d)

    p0 = np.array([0.0, 0.0, 0.2])
    pick = p0 + move(20, [0.3, 0.1, 0.0])
    lift = pick[-1] + move(n_quick, [0.0, 0.0, 0.08])
    x = np.vstack([np.tile(p0, (8, 1)), pick, np.tile(pick[-1], (10, 1)), lift,
                   np.tile(lift[-1], (8, 1))])
    x = x + np.random.default_rng(seed).normal(0, 0.001, x.shape)
    return RawDemo(np.arange(len(x)) / 10.0, x, {'cup': RigidTransform(None, [0.3, 0.1, 0.2])},
                   name)


def test_a_split_piece_too_short_for_a_demo_goes_alone():
    # bag_2's lift of 3 samples makes a piece of 4 (0.3 s): too few for a demo, while its 2 s
    # pick is a good one
    recs = [quick_lift_after_a_pick('bag_0', 0, 20), quick_lift_after_a_pick('bag_1', 1, 20),
            quick_lift_after_a_pick('bag_2', 2, 3)]
    report = Pipeline(split=True).run(recs).report
    assert [r.name for r in report.rows] == [
        'bag_0/0', 'bag_0/1', 'bag_1/0', 'bag_1/1', 'bag_2/0', 'bag_2/1'
    ]
    assert report.kept == ['bag_0/0', 'bag_0/1', 'bag_1/0', 'bag_1/1', 'bag_2/0']
    short = report.rows[-1]
    assert (short.source, short.stage, short.reason) == (
        'bag_2', 'segmentation', "demo 'bag_2/1', field 'times': 4 samples, need at least 5"
    )
    assert short.motion_duration == pytest.approx(0.3) and short.final_duration is None
    line = report.format().splitlines()[6]
    assert line.split()[:4] == ['bag_2/1', 'no', '4.80', '0.30']
    assert line.endswith("segmentation: demo 'bag_2/1', field 'times': 4 samples, need at least 5")


def test_without_cropping_each_recording_is_kept_whole():
    recs = raw_pick_and_place(4, seed=3)
    raws = [r.raw for r in recs]
    whole = Pipeline(crop=False, alignment='normalize').run(raws)
    cropped = Pipeline(alignment='normalize').run(raws)
    for row, rec in zip(whole.report.rows, recs):
        assert row.motion_duration == row.raw_duration == rec.raw.duration
    rests = [
        (r.truth.onset + len(r.raw.times) - r.truth.stop) / RATE for r in recs
    ]  # pause seconds, >= 1 s
    for row, rest in zip(cropped.report.rows, rests):
        assert row.raw_duration - row.motion_duration > 0.8 * rest


def test_outlier_removal_cannot_eat_the_data_set():
    """
    Outlier removal cannot eat the data set.

    No test below outlier_min_set demos; at most outlier_max_fraction removed; never below
    min_demos.
    """
    recs = raw_pick_and_place(12, seed=21)
    far = [with_changes(recs[0].raw, 'far_0', states=recs[0].raw.states + [0.0, 0.2, 0.0]),
           with_changes(recs[1].raw, 'far_1', states=recs[1].raw.states + [0.0, -0.25, 0.0]),
           with_changes(recs[2].raw, 'far_2', states=recs[2].raw.states + [0.25, 0.0, 0.0])]
    raws = [r.raw for r in recs[3:]] + far                             # 9 clean + 3 far = 12
    small = Pipeline().run(raws[:5])  # 5 demos: no outlier test at all
    assert small.report.removed == [] and small.report.outlier_rounds == 0
    assert small.report.notes == ['outlier removal skipped: 5 demo(s), it runs on at least 8']
    assert sorted(Pipeline().run(raws).report.removed) == [
        'far_0',
        'far_1',
        'far_2',
    ]  # 3 = 25 % of 12
    capped = Pipeline(outlier_max_fraction=0.2).run(raws)  # at most 2 of 12 (rounded down)
    assert len(capped.report.removed) == 2 and set(capped.report.removed) < {
        'far_0',
        'far_1',
        'far_2',
    }
    (note,) = [n for n in capped.report.notes if n.startswith('outlier kept: ')]
    (spared,) = {'far_0', 'far_1', 'far_2'} - set(capped.report.removed)
    assert note.startswith(f"outlier kept: '{spared}' ") and 'limit of 2 of 12 demos' in note
    floor = Pipeline(outlier_max_fraction=0.9, min_demos=10).run(raws)  # 12 - 2 = 10 = min_demos
    assert len(floor.report.removed) == 2 and 'min_demos 10' in floor.report.notes[-1]
    with pytest.raises(PreprocessError, match=r'kept 5 of 5 demo\(s\), need at least 6'):
        Pipeline(min_demos=6).run(raws[:5])
    for bad, text in (
        (dict(min_demos=1), 'min_demos must be >= 2'),
        (dict(outlier_min_set=2), 'outlier_min_set'),
        (dict(outlier_max_fraction=1.0), 'outlier_max_fraction must lie in'),
    ):
        with pytest.raises(TPProMPError, match=text):
            Pipeline(**bad)


def test_the_order_of_the_demos_does_not_change_the_model():
    # 6 realistic recordings (an even number: the two middle durations tie for the DTW
    # reference) through the learner's cropping + DTW pipeline, in three orders
    from tp_promp_ros.core.auto import preprocess
    from tp_promp_ros.datasets.realistic import realistic_split
    from tp_promp_ros.nodes.training import TrainingConfig

    split = realistic_split('pick_place', seed=1001, n_train=6, n_test=1)
    demos = [r.demo() for r in split.train]
    pipeline = TrainingConfig('', '', auto=False).pipeline()
    z = np.linspace(0.0, 1.0, 50)
    means = []
    for order in (demos, demos[::-1], demos[3:] + demos[:3]):
        prepared, report = preprocess(pipeline, order)
        assert sorted(d.name for d in prepared) == sorted(d.name for d in demos), report
        means.append(TPProMP.fit(prepared).predict(split.test[0].frames, z)[0])
    np.testing.assert_allclose(means[1], means[0], atol=1e-9)
    np.testing.assert_allclose(means[2], means[0], atol=1e-9)


def test_the_order_of_the_recordings_does_not_change_the_object_templates():
    # 6 recordings seeing 4 noisy tracked parts per object (2 mm), one with a part occluded:
    # the template, which fixes every fitted object frame, is chosen by content in any order
    raws = [r.raw for r in raw_pick_and_place(6, seed=17, n_parts=4, part_noise=0.002)]
    hidden = raws[2].objects['object_b'].copy()
    hidden[1] = np.nan
    raws[2] = with_changes(raws[2], raws[2].name, objects={**raws[2].objects, 'object_b': hidden})
    results = [Pipeline().run(order) for order in
               (raws, raws[::-1], [raws[k] for k in (3, 0, 5, 2, 4, 1)])]
    first = demos_of(results[0])
    assert sorted(first) == [r.name for r in raws]
    for result in results:
        assert result.report.templates == results[0].report.templates
        for name, demo in demos_of(result).items():
            np.testing.assert_array_equal(demo.times, first[name].times)
            np.testing.assert_array_equal(demo.states, first[name].states)
            for frame, pose in demo.frames.items():
                np.testing.assert_array_equal(pose.A, first[name].frames[frame].A)
                np.testing.assert_array_equal(pose.b, first[name].frames[frame].b)
