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
predictor_node as a real process: a replayed clock jumping back, and what it refuses at start.

Each test starts its own predictor (its own name and topics).
"""

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from test_nodes_predictor import fit, predictor_args, Rig, scene
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.testing.client import call, spin_for, wait_matched
from tp_promp_ros.testing.launch import NodeProcess


def remapped(name):
    """Return (topics, args) of a predictor named ``name`` with topics of its own."""
    topics = {f: f'/{name}/{f}/pose' for f in ('object_a', 'object_b')}
    args = ['-r', f'__node:={name}']
    args += [a for f, t in topics.items() for a in ('-p', f'pose_topics.{f}:={t}')]
    return topics, args


def test_predictions_go_on_after_the_replayed_clock_jumps_back(launch, node, tmp_path):
    save_model(fit(31), tmp_path / 'model.npz')
    topics, args = remapped('sim_predictor')
    clock = node.create_publisher(Clock, '/clock', 10)
    sim = ['-p', 'use_sim_time:=true', *args]
    with launch(predictor_args(tmp_path / 'model.npz', '/sim_predictor/model', *sim)) as proc:
        rig = Rig(node, 'sim_predictor', topics).match_poses()
        wait_matched(node, clock)
        now = {'s': 1000.0}  # the replayed time, running at wall speed as bag_replay --clock's

        def tick():
            now['s'] += 0.02
            sec = int(now['s'])
            clock.publish(Clock(clock=Time(sec=sec, nanosec=int((now['s'] - sec) * 1e9))))

        ticker = node.create_timer(0.02, tick)
        try:
            spin_for(node, 0.2)
            rig.path_stamped(rig.publish(scene(1)))
            first = mark = proc.mark()
            # a replay starting over, and the second pass of --loop: each must give its Path
            for start, seed in ((10.0, 2), (20.0, 3), (10.0, 4)):
                jump = now['s'] - start
                now['s'] = start
                spin_for(node, 0.2)  # the predictor sees the new time before the poses
                rig.path_stamped(rig.publish(scene(seed)))
                if jump > 0:  # logged at the first reading after it (the last one before: older)
                    line = proc.wait_for(r'^\[INFO\].*node clock went back [\d.]+ s', since=mark)
                    logged = float(line.split('went back ')[1].split()[0])
                    assert jump - 1.0 < logged <= jump, line
                    mark = proc.mark()
        finally:
            node.destroy_timer(ticker)
        assert len(proc.lines_matching('node clock went back', since=first)) == 2  # once a jump


def refusal_at_start(args):
    """Run a predictor that must refuse to start: its one error line (exit status 2)."""
    proc = NodeProcess(args)
    try:
        assert proc.proc.wait(timeout=30) == 2, proc.output
    finally:
        proc.kill()
        proc.stop()
    assert not proc.lines_matching('^READY'), proc.output
    errors = proc.lines_matching('^error: ')
    assert len(errors) == 1, proc.output
    return errors[0]


def test_a_model_in_a_directory_every_user_may_write_is_refused_at_start(tmp_path):
    shared = tmp_path / 'shared'
    shared.mkdir()
    save_model(fit(31), shared / 'model.npz')
    shared.chmod(0o1777)  # like /tmp
    _, args = remapped('shared_predictor')
    assert refusal_at_start(
        predictor_args(shared / 'model.npz', '/shared_predictor/model', *args)
    ) == (
        f'error: TrustError: model_dir is empty and the directory of model_path, {shared}, is '
        'writable by every user (world-writable or sticky, like /tmp): any of them could choose '
        'the model; put the model in a directory of its own or set model_dir'
    )


def test_settings_and_a_model_over_the_work_budget_are_refused_at_start(tmp_path):
    # 72 weights: 1800 points fit the budget, 5000 do not
    save_model(fit(31), tmp_path / 'model.npz')
    _, args = remapped('budget_predictor')
    line = refusal_at_start(
        predictor_args(tmp_path / 'model.npz', '/budget_predictor/model', *args,
                       '-p', 'n_points:=5000')
    )
    assert line == (
        f'error: ConfigError: model_path {tmp_path / "model.npz"}: n_points 5000 x 72 model '
        'weights with up to 22 via-points would take about 120 ms per prediction, over the 50 ms '
        'budget; set a smaller n_points or train a smaller model'
    )


def test_ros_arguments_rcl_cannot_parse_are_refused_at_start_in_one_line(tmp_path):
    # were a traceback from rclpy.init and status 1
    _, args = remapped('args_predictor')
    missing = tmp_path / 'predictor.yaml'
    assert refusal_at_start(predictor_args(tmp_path / 'model.npz', '/args_predictor/model',
                                           *args, '--params-file', str(missing))) == (
        "error: bad ROS arguments: failed to initialize rcl: Couldn't parse params file: "
        f"'--params-file {missing}'. Error: Error opening YAML file")
    assert refusal_at_start(predictor_args(tmp_path / 'model.npz', '/args_predictor/model',
                                           *args, '-p', 'fixed_frame:=')) == (
        "error: bad ROS arguments: failed to initialize rcl: Couldn't parse parameter override "
        "rule: '-p fixed_frame:='")


def test_a_topic_parameter_that_is_no_topic_name_is_refused_at_start_naming_it(tmp_path):
    # was rclpy's three-line InvalidTopicNameException, naming no parameter
    save_model(fit(31), tmp_path / 'model.npz')
    _, args = remapped('topic_predictor')
    for parameter, value, reason in (
            ('pose_topics.object_a', 'bad//topic', "topic name must not contain repeated '/'"),
            ('observed_topic', '1abc', 'topic name token must not start with a number'),
            ('model_topic', '~/x{', 'topic name must not have unmatched (unbalanced) curly '
                                    "braces '{}'")):
        assert refusal_at_start(predictor_args(tmp_path / 'model.npz', '/topic_predictor/model',
                                               *args, '-p', f'{parameter}:={value}')) == (
            f"error: ConfigError: parameter {parameter}: '{value}' is not a topic name: {reason}")


def test_the_learners_objects_empty_or_twice_are_refused_at_start_naming_them(tmp_path):
    # were ParameterUninitializedException ('not initialized') and
    # ParameterAlreadyDeclaredException about object_topics.a
    for given, line in (
            ('[]', 'error: ConfigError: parameter objects: given as an empty list, which has no '
                   "type in ROS 2; expected a value like its default ['object_a', 'object_b']"),
            ('[a, b, a]', "error: ConfigError: parameter objects: ['a'] given twice; each object "
                          'once, in model order')):
        assert refusal_at_start(['-m', 'tp_promp_ros.nodes.learner_node', '--ros-args', '-p',
                                 f'bag_path:={tmp_path}', '-p', f'objects:={given}']) == line


def test_a_relative_model_path_is_joined_to_its_directory_once(launch, node, tmp_path):
    (tmp_path / 'trusted').mkdir()
    save_model(fit(31), tmp_path / 'trusted' / 'model.npz')
    _, args = remapped('relative_predictor')
    for cwd, extra, loaded in (
        (tmp_path, [], tmp_path / 'trusted' / 'model.npz'),  # model_dir empty: from cwd
        ('/', ['-p', f'model_dir:={tmp_path}'], 'trusted/model.npz'),  # in model_dir
    ):
        command = predictor_args('trusted/model.npz', '/relative_predictor/model', *args, *extra)
        with launch(command, cwd=cwd) as proc:
            assert f'model={loaded} ' in proc.lines_matching('^READY')[0], proc.output
            reply = call(node, Trigger, '/relative_predictor/reload', Trigger.Request(),
                         idempotent=True)
            assert reply.success, reply.message
