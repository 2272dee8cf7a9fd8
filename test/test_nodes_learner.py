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
learner_node as a real process.

Bags (mcap and sqlite3) -> model file, ~/model, ~/train, bad bags, preprocessing.
"""

from dataclasses import replace
import os
import re
import signal
import struct
import time

from msg_adapters import default_pose_topic
from msg_adapters.bags import (
    demo_bag_messages,
    find_bags,
    POSE_STAMPED,
    pose_stamped,
    read_demo_bag,
    START_NS,
    TRANSFORM_STAMPED,
    write_bag,
)
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters
import rclpy
from rclpy.parameter import Parameter
from std_msgs.msg import String
from std_srvs.srv import Trigger
from tp_promp_ros.core.auto import (
    Candidate, MARGIN, preprocess, preprocessing_variants, ranked, Score)
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.limits import MAX_WEIGHTS
from tp_promp_ros.core.model_file import load_model
from tp_promp_ros.core.observe import calibrate_observation, TRUST_KEY
from tp_promp_ros.core.preprocess import PAPER_DT, Pipeline
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.realistic import EXPORTS, realistic_recordings, RealisticConfig
from tp_promp_ros.datasets.realistic import write_recording_bags
from tp_promp_ros.datasets.recordings import raw_pick_and_place
from tp_promp_ros.datasets.synthetic import DEFAULT_CONFIG, pick_and_place, pick_and_place_scene
from tp_promp_ros.datasets.synthetic_tasks import shooting_with_truth
from tp_promp_ros.nodes.common import LATCHED
from tp_promp_ros.nodes.training import train, TrainingConfig, TrainingError
from tp_promp_ros.testing.client import call, Collector, spin_until

GRIPPER = '/gripper/pose'
TOPICS = {'object_a': '/object_a/pose', 'object_b': '/object_b/pose'}
N_RBF = 8
PHASES = np.linspace(0, 1, 30)
#: One demo per bag as recorded (no preprocessing): the model equals TPProMP.fit on the demos.
AS_RECORDED = ('-p', 'preprocess:=false')


@pytest.fixture(scope='module')
def demos():
    return pick_and_place(6, seed=21)


def write_demos(folder, demos, start=0):
    """Bags alternating mcap + PoseStamped gripper and sqlite3 + TransformStamped gripper."""
    for i, demo in enumerate(demos, start):
        kind, storage = (POSE_STAMPED, 'mcap') if i % 2 == 0 else (TRANSFORM_STAMPED, 'sqlite3')
        write_bag(
            folder / f'bag_{i}',
            demo_bag_messages(demo, GRIPPER, TOPICS, gripper_msgtype=kind),
            storage,
        )


def write_bad_bags(folder, demo):
    good = demo_bag_messages(demo, GRIPPER, TOPICS)
    write_bag(folder / 'bad_missing_topic', [m for m in good if m[0] != '/object_b/pose'])
    nan = [
        (
            m
            if m[0] != GRIPPER or m[2] != START_NS
            else (m[0], m[1], m[2], pose_stamped(m[2], 'world', [np.nan] * 3, [0, 0, 0, 1]))
        )
        for m in good
    ]
    write_bag(folder / 'bad_nan', nan, 'sqlite3')
    write_bag(
        folder / 'bad_short', [m for m in good if m[0] != GRIPPER or m[2] < START_NS + 100_000_000]
    )
    write_bag(folder / 'bad_unreadable', good)
    data = folder / 'bad_unreadable' / 'bad_unreadable.mcap'
    data.write_bytes(b'not an mcap file at all')
    (folder / 'bad_empty_dir').mkdir()
    write_bag(folder / 'bad_damaged_chunk', good)
    damage_first_message(folder / 'bad_damaged_chunk' / 'bad_damaged_chunk.mcap')


def damage_first_message(mcap):
    """Flip the 3 top bytes of the length of the first message record in the first chunk."""
    data = bytearray(mcap.read_bytes())
    at = 8  # after the magic: records of opcode (1 byte) + length (u64) + content
    while data[at] != 0x06:  # to the first chunk
        at += 9 + struct.unpack_from('<Q', data, at + 1)[0]
    compression = struct.unpack_from('<I', data, at + 9 + 28)[0]
    at += 9 + 32 + compression + 8  # times, size, crc, compression name, records length
    while data[at] != 0x05:  # to its first message record
        at += 9 + struct.unpack_from('<Q', data, at + 1)[0]
    data[at + 6:at + 9] = bytes(b ^ 0xFF for b in data[at + 6:at + 9])
    mcap.write_bytes(bytes(data))


def write_recordings(folder, recordings):
    """
    Raw recordings (:class:`RawDemo`.

    Rests around the motion, sensor noise) as bags named after them.
    """
    for raw in recordings:
        recorded = Demo(raw.times, raw.states, raw.objects, raw.name)
        write_bag(folder / raw.name, demo_bag_messages(recorded, GRIPPER, TOPICS))


def learner_args(bags, model, *extra):
    """Return the learner with fixed settings (auto off), n_rbf = N_RBF."""
    return [
        '-m',
        'tp_promp_ros.nodes.learner_node',
        '--ros-args',
        '-p',
        f'bag_path:={bags}',
        '-p',
        f'model_path:={model}',
        '-p',
        f'n_rbf:={N_RBF}',
        '-p',
        'auto:=false',
        *extra,
    ]


def assert_same_predictions(model, reference, seed=3):
    """Equal world predictions (1e-6 m) for a scene neither was trained on."""
    scene = pick_and_place_scene(np.random.default_rng(seed), 'test')
    assert model.frame_names == reference.frame_names
    mean, cov = model.predict(scene, PHASES)
    ref_mean, ref_cov = reference.predict(scene, PHASES)
    assert np.abs(mean - ref_mean).max() < 1e-6
    assert np.abs(cov - ref_cov).max() < 1e-9


def test_learner_trains_from_mcap_and_sqlite3_bags_and_announces_the_model(
    tmp_path, demos, launch, node
):
    write_demos(tmp_path / 'bags', demos)
    model_file = tmp_path / 'out' / 'model.npz'
    with launch(learner_args(tmp_path / 'bags', model_file, *AS_RECORDED)) as proc:
        ready = proc.lines_matching('^READY')[0]
        assert 'trained on 6 of 6 demos given' in ready and str(model_file) in ready
        announced = Collector(node, String, '/learner_node/model', LATCHED).wait(
            1
        )  # latched: sent before we joined
        assert announced.data == str(model_file)
        model = load_model(model_file, TPProMP)
        assert model.summary['demos'] == [f'bag_{i}' for i in range(6)]
        assert_same_predictions(model, TPProMP.fit(demos, basis=Basis(n_rbf=N_RBF)))
        assert proc.alive()


def test_bad_bags_are_skipped_by_name_with_the_reason(tmp_path, demos, launch):
    write_demos(tmp_path / 'bags', demos[:3])
    write_bad_bags(tmp_path / 'bags', demos[3])
    model_file = tmp_path / 'model.npz'
    with launch(
        learner_args(tmp_path / 'bags', model_file, *AS_RECORDED, '-p', 'min_demos:=3')
    ) as proc:
        assert 'trained on 3 of 9 demos given' in proc.lines_matching('^READY')[0]
        log = proc.output
        assert "skipped bag 'bad_missing_topic': missing topic(s) ['/object_b/pose']" in log
        assert (
            "skipped bag 'bad_nan': gripper pose on '/gripper/pose' is not finite at sample 0"
            in log
        )
        assert "skipped demo 'bad_short', field 'times': 3 samples, need at least 5" in log
        assert "skipped bag 'bad_unreadable': unreadable bag (" in log
        assert "skipped bag 'bad_empty_dir': not a bag" in log
        # rosbags' own OverflowError on a mangled record length (it used to end the node)
        assert (
            "skipped bag 'bad_damaged_chunk': unreadable bag (OverflowError: cannot fit 'int' "
            'into an index-sized integer)' in log
        )
        assert_same_predictions(
            load_model(model_file, TPProMP), TPProMP.fit(demos[:3], basis=Basis(n_rbf=N_RBF))
        )
        assert proc.alive()


def test_more_demos_than_max_demos_are_refused_and_the_model_file_stays(tmp_path, demos):
    bags = tmp_path / 'bags'
    write_demos(bags, demos[:5])
    model_file = tmp_path / 'model.npz'
    model_file.write_bytes(b'previous model')
    config = TrainingConfig(str(bags), str(model_file), min_demos=2, max_demos=4, auto=False,
                            preprocess=False)
    with pytest.raises(TrainingError, match=r'5 demos in .*bags, more than max_demos 4: '
                                            r'training refused .* raise max_demos or train on '
                                            r'fewer recordings; model file .* left untouched'):
        train(config)
    assert model_file.read_bytes() == b'previous model'
    assert train(replace(config, max_demos=5)).model.summary['n_demos'] == 5


def test_a_training_that_lost_demos_does_not_replace_a_better_fed_model(tmp_path, demos):
    bags, model_file = tmp_path / 'bags', tmp_path / 'model.npz'
    write_demos(bags, demos)
    config = TrainingConfig(str(bags), str(model_file), min_demos=2, auto=False, preprocess=False,
                            calibrate_observation=False, n_rbf=N_RBF)
    assert train(config).model.summary['n_demos'] == 6
    good = model_file.read_bytes()
    for k in (1, 4):  # two bags of the six damaged: the others still train
        for f in (bags / f'bag_{k}').iterdir():
            if f.suffix in ('.mcap', '.db3'):
                f.write_bytes(b'damaged')
    with pytest.raises(TrainingError, match=(
            rf'not replacing the model in {model_file}, trained on 6 demos, with one trained '
            r'on 4 of the 6 demos given \(2 skipped or dropped: fix or remove those bags, or '
            rf'remove the model file to replace it\); model file {model_file} left untouched\n'
            r"  bag 'bag_1': unreadable bag .*\n  bag 'bag_4': unreadable bag")):
        train(config)
    assert model_file.read_bytes() == good
    # four bags given, none lost: the user's choice, the model replaced
    fewer = tmp_path / 'fewer'
    write_demos(fewer, demos[:4])
    assert train(replace(config, bag_path=str(fewer))).model.summary['n_demos'] == 4
    assert load_model(model_file, TPProMP).summary['n_demos'] == 4


def test_a_mixture_too_small_to_validate_trains_as_set_and_merged_stamps_are_counted(tmp_path):
    # 4 pours, 2 of each: a 2-component mixture has 2 demos a component, 1 short in every fold
    recordings = realistic_recordings('pouring', 4, seed=3)
    write_recording_bags(recordings, tmp_path / 'bags')
    topics = {'pitcher': '/pitcher/pose', 'cup': '/cup/pose'}
    report = train(TrainingConfig(str(tmp_path / 'bags'), str(tmp_path / 'model.npz'),
                                  object_topics=topics, n_components=2,
                                  calibrate_observation=False))
    assert report.model.n_components == 2 and len(report.demos) == 4
    assert report.notes[0].startswith(
        'auto: leave-one-demo-out of a 2-component mixture (2 per component in every fold) '
        'needs at least 5 demos, got 4; trained with frames')
    # the preprocessing table counts each demo's merged stamps, as the summary does, with the
    # preprocessing fixed or chosen by auto (4 pick-and-place demos: validated)
    for report in (report, train(TrainingConfig(
            str(write_recording_bags(realistic_recordings('pick_place', 4, seed=11),
                                     tmp_path / 'picks')[0].parent),
            str(tmp_path / 'picks.npz'), calibrate_observation=False))):
        rows = report.model.summary['preprocessing']['demos']
        assert {r['name']: r['merged'] for r in rows if r['merged']} == report.merged != {}
    assert 'auto' in report.model.summary


def test_a_mixture_component_of_one_demo_is_warned_of(tmp_path):
    # 5 pick-and-place demos (one mode) in 2 components at the default settings: k-means finds
    # no 2 + 3 split of them (seed 5), one component holds a single demo
    write_recording_bags(realistic_recordings('pick_place', 5, seed=5), tmp_path / 'bags')
    config = TrainingConfig(str(tmp_path / 'bags'), str(tmp_path / 'model.npz'), n_components=2,
                            calibrate_observation=False, auto=False)
    report = train(config)
    assert np.bincount(report.model.train_labels).tolist() == [1, 4]
    assert report.warnings() == [
        'mixture component 0 holds 1 of the 5 demos (weight 0.20), fewer than the 2 a '
        'component learns its spread from: fewer components (n_components) or more demos of '
        'each mode help']
    # 6 pours, 3 of each: no warning
    write_recording_bags(realistic_recordings('pouring', 6, seed=3), tmp_path / 'pours')
    report = train(replace(config, bag_path=str(tmp_path / 'pours'), object_topics={
        'pitcher': '/pitcher/pose', 'cup': '/cup/pose'}))
    assert np.bincount(report.model.train_labels).min() >= 2 and report.warnings() == []


def test_a_model_path_that_cannot_be_written_is_refused_before_training(tmp_path, demos):
    bags, blocker = tmp_path / 'bags', tmp_path / 'a_file'
    write_demos(bags, demos[:2])
    blocker.write_text('x')
    config = TrainingConfig(str(bags), str(blocker / 'model.npz'), min_demos=2, auto=False,
                            preprocess=False)
    with pytest.raises(TrainingError, match=rf'model_path {blocker}/model.npz: cannot make its '
                                            r'folder \(File exists\); nothing trained'):
        train(config)
    # a symlink loop (was Python's RuntimeError from Path.resolve)
    loop = tmp_path / 'loop.npz'
    loop.symlink_to(loop)
    with pytest.raises(TrainingError, match=rf'^model_path {loop}: cannot resolve it \(.*'
                                            r'[Ss]ymlink loop.*\); nothing trained$'):
        train(replace(config, model_path=str(loop)))


def test_too_few_demos_keep_the_previous_model_and_train_retrains(tmp_path, demos, launch, node):
    bags = tmp_path / 'bags'
    write_demos(bags, demos[:1])
    write_bad_bags(bags, demos[1])
    model_file = tmp_path / 'model.npz'
    model_file.write_bytes(b'previous model')
    with launch(learner_args(bags, model_file, *AS_RECORDED)) as proc:
        assert 'untrained: 1 usable demo(s)' in proc.lines_matching('^READY')[0]
        assert proc.lines_matching(
            r'training failed: 1 usable demo\(s\) in .* need at least 2; model file .* '
            r'left untouched'
        )
        assert model_file.read_bytes() == b'previous model'
        models = Collector(node, String, '/learner_node/model', LATCHED)

        failed = call(node, Trigger, '/learner_node/train', Trigger.Request())
        assert (
            not failed.success
            and 'need at least 2' in failed.message
            and 'bad_nan' in failed.message
        )
        assert model_file.read_bytes() == b'previous model' and models.messages == []

        write_demos(bags, demos[2:5], start=2)  # more data arrives; retrain on request
        done = call(node, Trigger, '/learner_node/train', Trigger.Request())
        assert done.success and 'trained on 4 of 10 demos given' in done.message, done.message
        assert models.wait(1).data == str(model_file)
        reference = TPProMP.fit([demos[0], *demos[2:5]], basis=Basis(n_rbf=N_RBF))
        assert_same_predictions(load_model(model_file, TPProMP), reference)
        assert proc.alive()


def test_learner_options_reach_the_fit(tmp_path, demos, launch):
    write_demos(tmp_path / 'bags', demos[:4])
    model_file = tmp_path / 'model.npz'
    with launch(
        learner_args(
            tmp_path / 'bags',
            model_file,
            '-p',
            'learner:=ridge',
            '-p',
            'poly_order:=1',
            '-p',
            'rbf_width:=0.2',
            '-p',
            'objects:=[object_b, object_a]',
            '-p',
            'frames:=all',
        )
    ):
        model = load_model(model_file, TPProMP)
    assert model.object_names == ('object_b', 'object_a') and model.frame_set == 'all'
    assert model.frame_names == (
        'object_b',
        'object_a',
        'object_b->object_a',
        'object_a->object_b',
    )
    assert model.basis == Basis(n_rbf=N_RBF, width=0.2, poly_order=1)
    assert model.summary['learner'] == 'ridge' and model.n_components == 1


def test_mixture_and_paired_frame_options(tmp_path, launch):
    """Shooting: the stroke lives in the puck->net frame; two components split the demos."""
    demos = [sd.demo for sd in shooting_with_truth(6, seed=2)]
    topics = {name: f'/{name}/pose' for name in demos[0].frames}
    for demo in demos:
        write_bag(tmp_path / 'bags' / demo.name, demo_bag_messages(demo, GRIPPER, topics))
    model_file = tmp_path / 'model.npz'
    args = learner_args(
        tmp_path / 'bags',
        model_file,
        '-p',
        'objects:=[puck, net]',
        '-p',
        'paired_frames:=true',
        '-p',
        'n_components:=2',
        '-p',
        'n_rbf:=4',
        '-p',
        'motion_threshold:=0.005',
    )
    with launch(args) as proc:
        assert "2 component(s), frames ['puck->net', 'net']" in proc.lines_matching('^READY')[0]
    model = load_model(model_file, TPProMP)
    assert model.frame_names == ('puck->net', 'net') and model.object_names == ('puck', 'net')
    assert model.n_components == 2 and len(model.train_labels) == 6


def test_training_errors_say_which_option_is_wrong(tmp_path):
    cases = [
        ({'bag_path': ''}, 'bag_path is empty'),
        ({'learner': 'gmm'}, "learner must be one of \\['em', 'ridge'\\], got 'gmm'"),
        ({'motion_threshold': 0.0}, 'motion_threshold must be a positive distance'),
        (
            {'object_topics': {'object_a': ''}},
            r"object topic of frame\(s\) \['object_a'\] is empty",
        ),
        ({'bag_path': str(tmp_path / 'nowhere')}, 'bag path is not a directory'),
        (
            {'n_components': -1},
            'n_components must be >= 1, or 0 to choose by held-out likelihood, got -1',
        ),
        ({'split_recordings': True, 'preprocess': False}, 'split_recordings needs preprocess'),
        ({'resample_dt': 0.0}, 'resample_dt must be a positive time step in seconds, got 0.0'),
        ({'alignment': 'warp'}, "alignment must be one of \\['dtw', 'normalize'\\], got 'warp'"),
        (
            {'outlier_sigma': -1.0},
            r'outlier_sigma must be >= 0 standard deviations \(0 = off\), got -1.0',
        ),
        ({'speed_threshold': 0.0}, 'speed_threshold must be a positive speed in m/s, got 0.0'),
        ({'min_demos': 1}, 'min_demos must be >= 2, got 1'),
        ({'max_demos': 1}, r'max_demos must lie in \[2, 1000\], got 1'),
        ({'min_demos': 8, 'max_demos': 6}, 'min_demos 8 exceeds max_demos 6: no number of demos'),
        ({'training_workers': -1}, r'training_workers must lie in \[0, 256\], got -1'),
        ({'outlier_min_set': 2}, 'outlier_min_set must be >= 3 demos, got 2'),
        ({'outlier_max_fraction': 1.0}, r'outlier_max_fraction must lie in \[0, 1\), got 1.0'),
        (
            {'frames': 'pairs'},
            "frames must be one of \\['objects', 'selected', 'all'\\], got 'pairs'",
        ),
        (
            {'frames': 'all', 'paired_frames': True},
            "paired_frames is frames 'selected', but frames is 'all'",
        ),
        # the weight dimension is bounded before a bag is read (MAX_WEIGHTS = 2400)
        (
            {'n_rbf': 397},
            r'model too large: weight dimension 3 dims x 2 frame\(s\) x 401 basis functions = '
            r"2406, .* from n_rbf 397, poly_order 3, frames 'objects' over 2 object\(s\);",
        ),
        (
            {'n_rbf': 82, 'frames': 'all', 'orientation': True},
            r'7 dims x 4 frame\(s\) x 86 basis functions = 2408, .*, orientation; lower n_rbf',
        ),
        (
            {'n_rbf': 396, 'n_components': 6},
            r'model too large: 6 components of weight dimension .* = 2400: their covariances',
        ),
        ({'n_rbf': 801}, 'n_rbf must lie in \\[1, 800\\], got 801'),
        ({'poly_order': 4}, 'poly_order must lie in \\[-1, 3\\], got 4'),
    ]
    for change, message in cases:
        config = TrainingConfig(
            **{'bag_path': str(tmp_path), 'model_path': str(tmp_path / 'm.npz'), **change}
        )
        with pytest.raises(TrainingError, match=message):
            train(config)


def test_orientation_parameter_learns_7d(tmp_path, demos, launch):
    folder = tmp_path / 'bags'
    for i, demo in enumerate(demos[:3]):
        yaw = np.linspace(0, 0.5 + 0.1 * i, len(demo.times))
        quats = np.column_stack(
            [np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2), np.cos(yaw / 2)]
        )
        rotated = Demo(demo.times, np.hstack([demo.states, quats]), demo.frames, demo.name)
        write_bag(folder / demo.name, demo_bag_messages(rotated, GRIPPER, TOPICS))
    with launch(
        learner_args(
            folder,
            tmp_path / 'model.npz',
            '-p',
            'orientation:=true',
            '-p',
            'learner:=ridge',
            '-p',
            'min_demos:=3',
        )
    ):
        assert load_model(tmp_path / 'model.npz', TPProMP).dim == 7


# -- preprocessing -------------------------------------------------------------------------------
def test_preprocessing_removes_an_outlier_logs_why_and_trains_on_the_rest(tmp_path, launch):
    recordings = [rec.raw for rec in raw_pick_and_place(5, seed=31)]
    far = raw_pick_and_place(1, seed=32)[0]
    # Starts 15 cm off to the side, the offset fading out along the motion: only the start point is
    # wrong.
    offset = np.array([0.0, 0.15, 0.0]) * (1.0 - far.truth.progress)[:, None]
    write_recordings(
        tmp_path / 'bags',
        recordings + [replace(far.raw, states=far.raw.states + offset, name='far_start')],
    )
    model_file = tmp_path / 'model.npz'
    # 6 demos: the outlier test only runs when asked (outlier_min_set); it may remove 1 (25 %,
    # rounded down)
    with launch(learner_args(tmp_path / 'bags', model_file, '-p', 'outlier_min_set:=6')) as proc:
        ready = proc.lines_matching('^READY')[0]
        assert (
            "trained on 5 of 6 demos given ['rec_0', 'rec_1', 'rec_2', 'rec_3', 'rec_4']" in ready
        ), proc.output
        assert proc.lines_matching(
            r"WARN.*dropped 'far_start' at outliers: start point [\d.]+ sigma from the mean"
        )
        # the rests around each motion are cropped, one warning each with the numbers
        for rec in recordings:
            assert proc.lines_matching(
                rf"WARN.*cropped '{rec.name}' to its motion: {rec.duration:.2f} s recorded, "
                r'[\d.]+ s kept \(rests of [\d.]+ s cut at the start, [\d.]+ s at the end\)'
            )
        assert "removed 1 in preprocessing: 'far_start' at outliers: start point" in ready
        assert proc.lines_matching(r'preprocessing:$')
        assert proc.lines_matching(
            r'^far_start +no +.*outliers: start point [\d.]+ sigma from the mean'
        )
        assert proc.lines_matching(r"^5 of 6 demos kept; alignment 'dtw' onto 'rec_\d'")
    summary = load_model(model_file, TPProMP).summary
    assert summary['demos'] == [f'rec_{i}' for i in range(5)]
    pre = summary['preprocessing']
    assert (
        pre['alignment'] == 'dtw'
        and pre['dt_s'] == PAPER_DT
        and pre['reference'] in summary['demos']
    )
    rows = {row['name']: row for row in pre['demos']}
    assert list(rows) == ['far_start', *summary['demos']]  # bag order
    assert not rows['far_start']['kept'] and rows['far_start']['stage'] == 'outliers'
    assert (
        'start point' in rows['far_start']['reason']
        and 'end point' not in rows['far_start']['reason']
    )
    assert all(
        rows[name]['kept'] and rows[name]['final_duration_s'] > 0 for name in summary['demos']
    )


def test_every_repaired_glitch_sample_is_a_warning_with_its_sample_time_and_distance(
    tmp_path, launch
):
    """
    4 recordings with 2 planted 5 cm glitches each.

    One WARN line per recording naming each repaired sample,
    its time and how far it was moved; the model's training summary lists the same repairs.
    """
    recs = raw_pick_and_place(4, seed=35, n_glitches=2)
    write_recordings(tmp_path / 'bags', [rec.raw for rec in recs])
    model_file = tmp_path / 'model.npz'
    with launch(learner_args(tmp_path / 'bags', model_file)) as proc:
        assert 'trained on 4 of 4 demos given' in proc.lines_matching('^READY')[0], proc.output
        for rec in recs:
            (line,) = proc.lines_matching(
                rf"WARN.*repaired 2 glitch sample\(s\) of '{rec.raw.name}': "
            )
            samples = re.findall(r'sample (\d+) \(t = ([\d.]+) s\) moved (\d+) mm', line)
            assert [int(k) for k, _, _ in samples] == rec.truth.glitches.tolist(), line
            assert [t for _, t, _ in samples] == [
                f'{rec.raw.times[k]:.2f}' for k in rec.truth.glitches
            ], line
            assert all(45 <= int(mm) <= 55 for _, _, mm in samples), line  # the 5 cm kick undone
    rows = load_model(model_file, TPProMP).summary['preprocessing']['demos']
    for row, rec in zip(rows, recs):
        assert [g['sample'] for g in row['repairs']] == rec.truth.glitches.tolist() and row[
            'glitches'
        ] == 2


def test_split_recordings_makes_one_demo_per_motion_of_a_long_bag(tmp_path, launch):
    """
    One bag: rest, there, rest, back, rest, there again, rest (1 s rests at 30 Hz.

    1 mm noise).
    """
    rec = raw_pick_and_place(1, seed=33)[0]
    onset, stop = rec.truth.onset, rec.truth.stop
    there = rec.truth.clean[onset:stop]
    n_rest = int(DEFAULT_CONFIG.rate_hz)
    start, end = np.repeat(there[:1], n_rest, axis=0), np.repeat(there[-1:], n_rest, axis=0)
    clean = np.vstack([start, there, end, there[::-1], start, there, end])
    positions = clean + np.random.default_rng(3).normal(0.0, 0.001, clean.shape)
    session = Demo(
        np.arange(len(clean)) / DEFAULT_CONFIG.rate_hz, positions, rec.raw.objects, 'session'
    )
    write_bag(tmp_path / 'session', demo_bag_messages(session, GRIPPER, TOPICS))
    model_file = tmp_path / 'model.npz'
    # Outlier removal off: the way back starts where the others end.  alignment: the option reaches
    # the pipeline.
    with launch(
        learner_args(
            tmp_path / 'session',
            model_file,
            '-p',
            'split_recordings:=true',
            '-p',
            'outlier_sigma:=0.0',
            '-p',
            'alignment:=normalize',
            '-p',
            'min_demos:=3',
        )
    ) as proc:
        assert (
            "trained on 3 of 3 demos given ['session/0', 'session/1', 'session/2']"
            in proc.lines_matching('^READY')[0]
        )
    summary = load_model(model_file, TPProMP).summary
    assert summary['demos'] == ['session/0', 'session/1', 'session/2']
    rows = summary['preprocessing']['demos']
    assert [(r['name'], r['source'], r['kept']) for r in rows] == [
        (f'session/{k}', 'session', True) for k in range(3)
    ]
    assert summary['preprocessing']['alignment'] == 'normalize'
    assert summary['preprocessing']['outlier_rounds'] == 0


def test_too_few_demos_after_preprocessing_leave_the_model_file_untouched(tmp_path):
    good = raw_pick_and_place(1, seed=34)[0].raw
    creeping = replace(
        good,
        name='creeping',
        states=np.linspace(good.states[0], good.states[0] + [0.05, 0, 0], len(good.times)),
    )  # 5 cm in about 4 s
    write_recordings(tmp_path / 'bags', [good, creeping])
    model_file = tmp_path / 'model.npz'
    model_file.write_bytes(b'previous model')
    with pytest.raises(TrainingError) as caught:
        train(TrainingConfig(str(tmp_path / 'bags'), str(model_file), n_rbf=N_RBF, auto=False))
    message = str(caught.value)
    assert message.startswith(
        f'preprocessing kept 1 of 2 demo(s), need at least 4 (min_demos); model file '
        f'{model_file} left untouched'
    )
    assert re.search(r'\ncreeping +no .* segmentation: .*no motion', message), message
    assert model_file.read_bytes() == b'previous model'


# -- realistic recordings: repeated stamps, no rests, few demos ----------------------------------
def test_repeated_stamps_lose_no_demo_and_whole_motions_are_not_cropped(tmp_path, launch):
    """
    The default pipeline (auto off) on 6 realistic recordings (DTW-export stamps.

    0 - 0.1 s rests): every demo trains, each run of equal stamps merged and counted, no recording
    cropped, no outlier test on 6 demos.
    """
    recs = realistic_recordings('pick_place', 6, seed=41)
    assert all(r.repeated > 0 for r in recs)
    write_recording_bags(recs, tmp_path / 'bags')
    model_file = tmp_path / 'model.npz'
    with launch(learner_args(tmp_path / 'bags', model_file)) as proc:
        ready = proc.lines_matching('^READY')[0]
        assert f'trained on 6 of 6 demos given {[r.name for r in recs]}' in ready, proc.output
        merged = ', '.join(f'{r.name} {r.repeated}' for r in recs)
        assert proc.lines_matching(
            rf'INFO.*repeated stamps merged \(samples per demo\): {merged}$'
        ), proc.output
        assert not proc.lines_matching(r'\[(WARN|ERROR)\]'), proc.output
    summary = load_model(model_file, TPProMP).summary
    assert summary['training'] == 'trained on 6 of 6 demos given' and summary['demos_given'] == 6
    assert summary['merged_samples'] == {r.name: r.repeated for r in recs}
    rows = summary['preprocessing']['demos']
    for row, rec in zip(rows, recs):
        assert row['kept'] and row['merged'] == rec.repeated
        assert (
            row['motion_duration_s']
            == row['raw_duration_s']
            == pytest.approx(rec.times[-1], abs=1e-6)
        )
        assert row['cut_start_s'] == row['cut_end_s'] == 0.0
    assert summary['preprocessing']['notes'] == [
        'outlier removal skipped: 6 demo(s), it runs on at least 8'
    ]


def test_a_bag_folder_whose_recordings_repeat_stamps_trains_on_every_demo(tmp_path, launch):
    """
    As recorded (no preprocessing), 7-D.

    The model is TPProMP.fit on the same recordings as core demos,
    repeated stamps merged by the same rule.
    """
    recs = realistic_recordings('pouring', 5, seed=42)
    write_recording_bags(
        recs, tmp_path / 'bags', object_noise=(0.0, 0.0)
    )  # frames as tracked, no jitter
    model_file = tmp_path / 'model.npz'
    with launch(
        learner_args(
            tmp_path / 'bags',
            model_file,
            *AS_RECORDED,
            '-p',
            'objects:=[pitcher, cup]',
            '-p',
            'orientation:=true',
        )
    ) as proc:
        assert 'trained on 5 of 5 demos given' in proc.lines_matching('^READY')[0], proc.output
    model = load_model(model_file, TPProMP)
    reference = TPProMP.fit([r.demo() for r in recs], basis=Basis(n_rbf=N_RBF))
    assert model.dim == 7 and model.summary['merged_samples'] == {r.name: r.repeated for r in recs}
    scene = realistic_recordings('pouring', 1, seed=43)[0].truth.frames
    mean, cov = model.predict(scene, PHASES)
    ref_mean, ref_cov = reference.predict(scene, PHASES)
    assert np.abs(mean - ref_mean).max() < 1e-6 and np.abs(cov - ref_cov).max() < 1e-9


def test_too_few_demos_after_preprocessing_log_error_and_leave_the_model(tmp_path, launch, node):
    """
    5 bags, 2 of them creeping 5 cm (no motion at 0.06 m/s).

    3 left < min_demos = 4, so ERROR and the old
    model file stays.
    """
    recs = realistic_recordings('shooting', 3, seed=44)
    still = [
        replace(
            r,
            name=f'still_{k}',
            states=np.linspace(r.states[0], r.states[0] + [0.05, 0, 0], len(r.times)),
        )
        for k, r in enumerate(realistic_recordings('shooting', 2, seed=45))
    ]
    write_recording_bags(recs + still, tmp_path / 'bags')
    model_file = tmp_path / 'model.npz'
    model_file.write_bytes(b'previous model')
    with launch(learner_args(tmp_path / 'bags', model_file, '-p', 'objects:=[puck, net]')) as proc:
        assert (
            'untrained: preprocessing kept 3 of 5 demo(s), need at least 4 (min_demos)'
            in proc.lines_matching('^READY')[0]
        ), proc.output
        assert proc.lines_matching(
            r'ERROR.*training failed: preprocessing kept 3 of 5 demo\(s\), need at least 4 '
            r'\(min_demos\); model file .* left untouched'
        )
        assert proc.lines_matching(r'^still_0 +no .*segmentation: .*no motion')
        assert model_file.read_bytes() == b'previous model'
        # two demos fewer asked for: trains on the 3 that move
        failed = call(node, Trigger, '/learner_node/train', Trigger.Request())
        assert not failed.success and model_file.read_bytes() == b'previous model'
    with launch(
        learner_args(
            tmp_path / 'bags', model_file, '-p', 'objects:=[puck, net]', '-p', 'min_demos:=3'
        )
    ) as proc:
        assert 'trained on 3 of 5 demos given' in proc.lines_matching('^READY')[0], proc.output
        for name in ('still_0', 'still_1'):
            assert proc.lines_matching(rf"WARN.*dropped '{name}' at segmentation: .*no motion")
    assert load_model(model_file, TPProMP).summary['training'] == 'trained on 3 of 5 demos given'


def test_a_slow_demo_is_kept_when_the_speed_threshold_is_lowered(tmp_path):
    """
    A small, slow motion (peak about 0.045 m/s) is 'no motion' at the default 0.06 m/s.

    A demo at 0.01 m/s.
    """
    recs = realistic_recordings('sweeping', 4, seed=46)
    start = recs[0].truth.states[0]
    slow = replace(
        recs[0], name='slow', states=start + 0.03 * (recs[0].truth.states - start)
    )  # 3 % of the path
    write_recording_bags(recs + [slow], tmp_path / 'bags')
    config = TrainingConfig(
        str(tmp_path / 'bags'),
        str(tmp_path / 'model.npz'),
        n_rbf=N_RBF,
        auto=False,  # the subject is segmentation: one fit, not the validation grid
        calibrate_observation=False,
        object_topics={'item': '/item/pose', 'dustpan': '/dustpan/pose'},
    )
    report = train(config)
    assert list(report.demos) == [r.name for r in recs]
    assert any(
        w.startswith("dropped 'slow' at segmentation: ") and 'never exceeds 0.06 m/s' in w
        for w in report.warnings()
    )
    lowered = train(replace(config, speed_threshold=0.01))
    assert list(lowered.demos) == [r.name for r in recs] + ['slow']
    assert not [w for w in lowered.warnings() if w.startswith('dropped')]


# -- auto ----------------------------------------------------------------------------------------
def test_auto_margin_reaches_the_choice(tmp_path):
    """
    auto_margin reaches the rule: 0 takes the lowest mean; a negative one is refused.

    What other margins choose is the core's (test_auto.py: ranked, fit_auto with margin 1e9).
    """
    write_recording_bags(realistic_recordings('sweeping', 5, seed=47), tmp_path / 'bags')
    config = TrainingConfig(
        str(tmp_path / 'bags'),
        str(tmp_path / 'model.npz'),
        calibrate_observation=False,  # the subject is the margin
        object_topics={'item': '/item/pose', 'dustpan': '/dustpan/pose'},
    )
    keys = ('preprocessing', 'frames', 'n_rbf')
    lowest = train(replace(config, auto_margin=0.0)).model.summary['auto']
    assert lowest['rule'].startswith('the simplest candidate within 0 paired standard errors')
    assert [lowest['chosen'][k] for k in keys] == [lowest['lowest_mean'][k] for k in keys]
    with pytest.raises(TrainingError, match='auto_margin'):
        train(replace(config, auto_margin=-1.0))


def test_by_default_the_learner_chooses_its_settings_by_leave_one_demo_out(tmp_path, launch):
    """
    Default parameters: frames x n_rbf x cropping / DTW on or off validated on the bags' own ...

    ... demos, with
    progress lines and the table in the log; the chosen candidate is fit on all demos.
    """
    write_recordings(tmp_path / 'bags', [rec.raw for rec in raw_pick_and_place(6, seed=41)])
    model_file = tmp_path / 'model.npz'
    with launch(
        [
            '-m',
            'tp_promp_ros.nodes.learner_node',
            '--ros-args',
            '-p',
            f'bag_path:={tmp_path / "bags"}',
            '-p',
            f'model_path:={model_file}',
        ],
        timeout=180.0,
    ) as proc:
        ready = proc.lines_matching('^READY')[0]
        assert 'chosen by leave-one-demo-out: preprocessing ' in ready, proc.output
        assert proc.lines_matching(r'auto: 60/60 candidates validated in [\d.]+ s, \d+ dropped'
                                   r' after their first folds; best so far ')
        assert proc.lines_matching(
            r'\]: auto: mean position distance \(m\) of the predicted mean to the left-out demo'
        )
        assert (
            len(
                proc.lines_matching(
                    r'^(none|crop|dtw|crop\+dtw) +(objects|selected|all) +\d+ +[\d.]+ '
                )
            )
            == 60
        )
        assert len(proc.lines_matching(r'<- chosen$')) == 1
    model = load_model(model_file, TPProMP)
    table = model.summary['auto']
    rows = table['candidates']
    assert {r['preprocessing'] for r in rows} == {'none', 'crop', 'dtw', 'crop+dtw'}
    assert {r['n_rbf'] for r in rows} == {5, 7, 10, 14, 21}
    assert {r['frames'] for r in rows} == {'objects', 'selected', 'all'}
    best = min((r for r in rows if not (r['failure'] or r['dropped_after'])),
               key=lambda r: r['error_m'])
    chosen = table['chosen']
    keys = ('preprocessing', 'frames', 'n_rbf')
    assert [table['lowest_mean'][k] for k in keys] == [best[k] for k in keys]
    # the learner's rule: the simplest within auto_margin paired standard errors of the lowest
    scores = [Score.from_dict(r) for r in rows]
    assert Candidate(*(chosen[k] for k in keys)) == ranked(scores, MARGIN)[0].candidate
    assert model.frame_set == chosen['frames'] and model.basis == Basis(n_rbf=chosen['n_rbf'])
    # the chosen settings fit on every demo the bags give, as the core does it
    demos = [read_demo_bag(b, GRIPPER, TOPICS) for b in find_bags(tmp_path / 'bags')]
    pipeline = preprocessing_variants(Pipeline())[chosen['preprocessing']]
    train_set = preprocess(pipeline, demos)[0]
    assert model.summary['demos'] == [d.name for d in train_set]
    assert ('preprocessing' in model.summary) == (pipeline is not None)
    core = TPProMP.fit(train_set, basis=Basis(n_rbf=chosen['n_rbf']), frames=chosen['frames'])
    assert_same_predictions(model, core)
    # the trust in an observed motion, chosen on the same demos as the core chooses it
    assert 'observation trust by leave-one-demo-out (' in ready
    assert model.summary['durations_s'] == core.summary['durations_s']
    reference = calibrate_observation(core, train_set).summary[TRUST_KEY]
    stored = model.summary[TRUST_KEY]
    for key in ('trust', 'duration_rate', 'mode_evidence', 'mode_end', 'candidates'):
        assert stored[key] == reference[key], key
    assert np.allclose(stored['rest_m'], reference['rest_m'], rtol=1e-9, atol=0)


def test_demos_that_all_last_the_same_are_said_to_tell_no_speed(tmp_path):
    """
    Recordings a time-aligning export wrote all last its reference's duration: a warning.

    It names the duration and the merged stamps; recordings at their own durations get none,
    nor do the aligned ones read with sample_rate, at their samples' own instants.
    """
    rate_hz = 12.5
    for export in EXPORTS:
        recordings = realistic_recordings('pick_place', 4, seed=49, rate_hz=rate_hz,
                                          config=RealisticConfig(export=export))
        write_recording_bags(recordings, tmp_path / export)
        report = train(TrainingConfig(str(tmp_path / export), str(tmp_path / f'{export}.npz'),
                                      auto=False, n_rbf=N_RBF,
                                      calibrate_observation=False, min_demos=3))
        durations = report.model.summary['durations_s']
        said = [w for w in report.warnings() if 'say nothing of how fast' in w]
        if export == 'warp':
            assert np.ptp(durations) > 0.1 and said == []
        else:
            merged = sum(report.merged.values())
            assert np.ptp(durations) < 1e-9 and merged > 0
            assert said == [
                f'all 4 demos last {durations[0]:.3f} s ({merged} repeated stamps merged: as a '
                "time-aligning export writes recordings, all on its reference's duration): "
                'their durations say nothing of how fast a motion goes, so an observed motion '
                f'(observed_topic) is placed in phase by {durations[0]:.3f} s +- 5 % alone, '
                'and a faster or slower one at the wrong phase; if the tracker sampled at a '
                'fixed rate, sample_rate set to it puts each sample at its own instant']
            # so set: each sample at its own instant, the durations the recordings' own
            timed = train(TrainingConfig(str(tmp_path / export), str(tmp_path / 'timed.npz'),
                                         auto=False, n_rbf=N_RBF, calibrate_observation=False,
                                         min_demos=3, sample_rate=rate_hz))
            assert timed.merged == {} and not [w for w in timed.warnings() if 'how fast' in w]
            truth = [r.truth.times[-1] for r in recordings]
            assert np.ptp(timed.model.summary['durations_s']) > 0.5 * np.ptp(truth)


def test_an_em_fit_that_does_not_settle_is_warned_of(tmp_path):
    # every 4th sample of 5 recordings: 6 - 10 samples a demo, under the basis's functions;
    # EM stops at its 100 iterations, the fit far off, and nothing else would say so
    objects = {f: default_pose_topic(f) for f in ('puck', 'net')}
    for step, warned in ((4, True), (1, False)):
        recordings = [replace(r, times=r.times[::step], states=r.states[::step])
                      for r in realistic_recordings('shooting', 5, seed=3)]
        write_recording_bags(recordings, tmp_path / f'every_{step}')
        report = train(TrainingConfig(str(tmp_path / f'every_{step}'),
                                      str(tmp_path / f'every_{step}.npz'),
                                      object_topics=objects, auto=False, preprocess=False,
                                      calibrate_observation=False))
        said = [w for w in report.warnings() if 'EM fit' in w]
        assert said == (['the EM fit stopped after 100 iterations, not settled: the model may be '
                         'unreliable; fewer RBFs (n_rbf) or more or longer demos help']
                        if warned else []), said


def test_the_learner_calibrates_the_observation_trust_unless_told_not_to(tmp_path, monkeypatch):
    write_recording_bags(realistic_recordings('sweeping', 4, seed=48), tmp_path / 'bags')
    config = TrainingConfig(
        str(tmp_path / 'bags'),
        str(tmp_path / 'model.npz'),
        n_rbf=N_RBF,
        auto=False,  # the subject is the calibration: one fit
        object_topics={'item': '/item/pose', 'dustpan': '/dustpan/pose'},
        min_demos=2,
    )
    report = train(config)
    table = report.model.summary[TRUST_KEY]
    assert len(table['trust']) == 3 and table['seconds'] > 0
    # the demos fit on are aligned in time (DTW): all last the reference's duration; the
    # duration prior of an observed motion is theirs as recorded, cropped to the motion
    # (Demo.recorded_duration)
    kept = [r for r in report.preprocessing.rows if r.kept]
    fitted, recorded = ([r.final_duration for r in kept], [r.motion_duration for r in kept])
    assert np.ptp(fitted) < 1e-9 and np.ptp(recorded) > 0.2
    assert report.model.summary['durations_s'] == recorded
    assert 'observation trust by leave-one-demo-out (' in report.describe()
    stored = load_model(config.model_path, TPProMP).summary[TRUST_KEY]
    assert stored == {k: v for k, v in table.items() if k != 'seconds'}  # timings not written
    # trained again on the same bags: the same file, byte for byte
    train(replace(config, model_path=str(tmp_path / 'again.npz')))
    assert (tmp_path / 'again.npz').read_bytes() == (tmp_path / 'model.npz').read_bytes()
    assert not [w for w in report.warnings() if 'observation trust' in w]
    # told not to: none, and no warning
    plain = train(replace(config, calibrate_observation=False))
    assert TRUST_KEY not in plain.model.summary
    assert 'observation trust' not in plain.describe() + ''.join(plain.warnings())
    # two demos cannot be held out: trained, uncalibrated, and a warning says why
    for bag in sorted((tmp_path / 'bags').iterdir())[2:]:
        for f in bag.iterdir():
            f.unlink()
        bag.rmdir()
    two = train(config)
    assert len(two.demos) == 2 and TRUST_KEY not in two.model.summary
    assert [w for w in two.warnings() if w.startswith(
        'observation trust not calibrated (calibrate_observation: needs 3 or more demos, got 2)')]
    # a calibration that fails in numpy: the model is written all the same, uncalibrated
    import tp_promp_ros.nodes.training as training

    def failing(*args, **kwargs):
        raise np.linalg.LinAlgError('Matrix is not positive definite')

    monkeypatch.setattr(training, 'calibrate_observation', failing)
    failed = train(config)
    assert TRUST_KEY not in load_model(config.model_path, TPProMP).summary
    assert [w for w in failed.warnings() if w.startswith(
        'observation trust not calibrated (Matrix is not positive definite)')]


def set_learner_parameters(node, **values):
    """Set the learner's parameters one by one, as ``ros2 param set`` does; the results."""
    request = SetParameters.Request(
        parameters=[Parameter(n, value=v).to_parameter_msg() for n, v in values.items()]
    )
    return call(node, SetParameters, '/learner_node/set_parameters', request).results


def test_a_model_too_large_to_load_is_refused_before_fitting_and_the_old_model_kept(
    tmp_path, demos, launch, node
):
    write_demos(tmp_path / 'bags', demos[:4])
    model_file = tmp_path / 'model.npz'
    with launch(learner_args(tmp_path / 'bags', model_file, *AS_RECORDED)) as proc:
        before = model_file.read_bytes()
        # n_rbf 1000 used to train for 30 s into a 290 MB file that TPProMP.load refuses
        refused = set_learner_parameters(node, n_rbf=1000)[0]
        assert not refused.successful and 'Max: 800' in refused.reason, refused.reason
        assert set_learner_parameters(node, n_rbf=500)[0].successful  # fits 1 object, not 2
        reply = call(node, Trigger, '/learner_node/train', Trigger.Request(), timeout=60.0)
        assert not reply.success and reply.message.startswith(
            'model too large: weight dimension 3 dims x 2 frame(s) x 504 basis functions = '
            f'3024, more than MAX_WEIGHTS = {MAX_WEIGHTS} '
        ), reply.message
        assert "frames 'objects' over 2 object(s); lower n_rbf" in reply.message
        # resample_dt 1e-4: 2e4+ samples per demo, a DTW of tens of GB (was MemoryError, no text)
        assert all(r.successful for r in set_learner_parameters(
            node, n_rbf=N_RBF, preprocess=True, resample_dt=1e-4))
        reply = call(node, Trigger, '/learner_node/train', Trigger.Request(), timeout=60.0)
        assert not reply.success and reply.message.startswith('preprocessing kept 0 of 4 demo(s)')
        assert re.search(
            r'bag_0 .*resampling.*samples at dt = 0\.0001 s, more than MAX_SAMPLES = 2000',
            reply.message), reply.message
        assert proc.lines_matching(r'\[ERROR\].*training failed: model too large')
        assert model_file.read_bytes() == before and proc.alive()


def test_running_out_of_memory_is_a_training_error_that_says_so(tmp_path, demos, monkeypatch):
    from tp_promp_ros.nodes import training

    write_demos(tmp_path / 'bags', demos[:4])
    model_file = tmp_path / 'model.npz'
    model_file.write_bytes(b'previous model')

    def out_of_memory(*args):
        raise MemoryError()

    monkeypatch.setattr(training, '_fit', out_of_memory)  # what n_rbf 5000 used to do
    config = TrainingConfig(str(tmp_path / 'bags'), str(model_file), auto=False, preprocess=False)
    with pytest.raises(TrainingError, match=r'^ran out of memory \(MemoryError\) reading, '
                                            r'preprocessing or fitting the demos in .*/bags: '
                                            r'lower n_rbf, .* model file .* left untouched$'):
        train(config)
    assert model_file.read_bytes() == b'previous model'


def test_text_from_bags_cannot_forge_log_lines(tmp_path, demos, launch):
    """A bag's name and the types in its metadata are logged escaped, one line per log call."""
    bags = tmp_path / 'bags'
    write_demos(bags, demos[:4])
    forged = '[ERROR] [1700000000.0] [learner_node]: forged'
    write_bag(bags / f'named\n{forged}', demo_bag_messages(demos[4], GRIPPER, TOPICS))
    write_bag(bags / 'typed', demo_bag_messages(demos[5], GRIPPER, TOPICS))
    meta = bags / 'typed' / 'metadata.yaml'
    topics = meta.read_text().split('  - message_count:')
    meta.write_text('  - message_count:'.join(
        t.replace(f'type: {POSE_STAMPED}', f'type: "{POSE_STAMPED}\\n{forged}"')
        if f'name: {GRIPPER}\n' in t else t for t in topics))
    with launch(learner_args(bags, tmp_path / 'model.npz', '-p', 'min_demos:=4')) as proc:
        assert 'trained on 5 of 6 demos given' in proc.lines_matching('^READY')[0]
        log = proc.output
    assert not [line for line in log.splitlines() if line.startswith(forged)]
    assert f"gripper topic '{GRIPPER}' has type {POSE_STAMPED}\\n{forged}, expected" in log
    assert f'named\\n{forged}' in log  # in the preprocessing table


def test_a_demo_too_long_to_fit_as_recorded_is_skipped_with_the_reason(
    tmp_path, demos, monkeypatch
):
    from tp_promp_ros.nodes import training

    bags = tmp_path / 'bags'
    write_demos(bags, demos[:4])
    t = np.linspace(demos[4].times[0], demos[4].times[-1], 3000)  # a 1 kHz recording, say
    dense = Demo(t, np.column_stack([np.interp(t, demos[4].times, x) for x in demos[4].states.T]),
                 demos[4].frames, 'dense')
    write_bag(bags / 'dense', demo_bag_messages(dense, GRIPPER, TOPICS))
    monkeypatch.setattr(training, 'MAX_RECORDED_SAMPLES', 2000)  # 20000 in earnest
    config = TrainingConfig(str(bags), str(tmp_path / 'model.npz'), auto=False, preprocess=False,
                            n_rbf=N_RBF)
    report = train(config)
    assert report.demos == tuple(f'bag_{i}' for i in range(4))
    assert report.skipped == ((
        'dense', "bag 'dense': 3000 samples, more than MAX_RECORDED_SAMPLES = 2000 for a demo "
        'fit as recorded (preprocess false, or auto); record at a lower rate, or resample it '
        '(preprocess true, auto false)'),)
    assert 'skipped 1: ' in report.describe()
    # resampled by the preprocessing it is kept
    assert 'dense' in train(replace(config, preprocess=True)).demos


def test_the_learner_answers_while_it_trains_and_a_second_train_is_busy(tmp_path, launch, node):
    """
    Training runs off the executor thread.

    While the start-up training (auto on 20 realistic recordings: about 2 s; 12 took 1.3 s, too
    close to the calls' own time under load) runs, a parameter get is answered within 1 s and
    ~/train answers at once that it is busy; READY and the model file come when the training
    ends (not before both answers: they came while it ran).  1 s, not 0.5: a fresh-clone CI
    run on a host running 2x slower than usual once missed 0.5 s (20 demos start two
    validation workers as the calls go out).  Both clients exist before the node starts and
    both calls go out together, so that no discovery of a new client falls into the training's
    2 s (under ``-n 2`` beside heavy tests it once let the training end before the busy call).
    """
    bags = tmp_path / 'bags'
    write_recording_bags(realistic_recordings('pick_place', 20, seed=3), bags)
    model_file = tmp_path / 'model.npz'
    args = ['-m', 'tp_promp_ros.nodes.learner_node', '--ros-args', '-p', f'bag_path:={bags}',
            '-p', f'model_path:={model_file}', '-p', 'objects:=[object_a, object_b]']
    getter = node.create_client(GetParameters, '/learner_node/get_parameters')
    trainer = node.create_client(Trigger, '/learner_node/train')
    with launch(args, ready='training started on ') as proc:
        assert getter.wait_for_service(timeout_sec=10.0) and trainer.wait_for_service(10.0)
        got = getter.call_async(GetParameters.Request(names=['n_rbf', 'auto']))
        busy = trainer.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, got, timeout_sec=1.0)
        assert got.done(), 'no answer within 1 s'
        assert [v.integer_value for v in got.result().values[:1]] == [21]
        assert got.result().values[1].bool_value
        rclpy.spin_until_future_complete(node, busy, timeout_sec=1.0)
        assert busy.done(), 'no answer within 1 s'
        assert not busy.result().success
        assert busy.result().message.startswith('busy: a training is running')
        # both answered while the start-up training ran: it had not ended, nothing written
        assert not proc.lines_matching('^READY') and not model_file.exists()
        ready = proc.wait_for('^READY', timeout=600.0)
        assert 'trained on 20 of 20 demos given' in ready and model_file.exists()
        assert len(proc.lines_matching('training started on ')) == 1  # the busy call queued none
        # SIGINT while a ~/train training runs: the node ends now, not when the training has
        trainer.call_async(Trigger.Request())
        since = len(proc.lines)
        spin_until(node, lambda: proc.lines_matching('training started on ', since), 10.0,
                   'the second training to start')
        os.killpg(proc.proc.pid, signal.SIGINT)
        began = time.monotonic()
        # its output if not: one fresh-clone CI run saw -6 (SIGABRT), not reproduced in 27 tries
        assert proc.proc.wait(timeout=10) == 0, '\n'.join(proc.lines[-40:])
        quit_s = time.monotonic() - began
        assert quit_s < 1.0, quit_s  # the training takes about 2 s
        assert not proc.lines_matching('training failed|Traceback|never retrieved', since)
        load_model(model_file, TPProMP)  # the one before, or the new one whole
