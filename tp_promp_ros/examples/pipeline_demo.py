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
The ROS pipeline end to end on the embedded sample bags; writes OUT/ros_pipeline.png.

    python -m tp_promp_ros.examples.pipeline_demo [--out DIR] [--rate R] [--n-rbf K]

1. learner_node (config/learner.yaml) trains on data/sample_bags/demos but
   HELD_OUT and writes OUT/model.npz;
2. predictor_node (config/predictor.yaml) loads it, following the gripper on
   /gripper/pose (observed_topic);
3. bag_replay plays the recorded object poses (data/sample_bags/object_poses,
   one object moving at a time) into the predictor, which answers each
   scene change with a Path;
4. a ~/condition call (nav_msgs/GetPlan) asks for the last scene's plan to
   end GOAL_SHIFT away from the predicted end;
5. bag_replay plays the held-out demo: the predictor follows its motion and
   publishes the rest of it as it goes, each path scored against the recording
   (tp_promp_ros.evaluation.following);
6. the figure shows the demos, every streamed Path, the conditioned plan and
   its goal, and the followed demo; the summary printed at the end gives the
   numbers.

Every node is a separate process, as with ``ros2 run``; every wait is bounded.
DDS traffic stays on this host unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise.
"""

import argparse
import os
from pathlib import Path
import sys
import time

import numpy as np

FIGURE = 'ros_pipeline.png'
#: Offset (m) of the conditioned goal from the last streamed path's end, and its std (m).
GOAL_SHIFT = np.array([0.0, 0.06, 0.04])
GOAL_STD = 0.003
#: Seconds the last replayed object poses stay current in the predictor (the bag ends before the
#: service call).
POSE_TIMEOUT = 60.0
#: The demo bag left out of the training, replayed for the predictor to follow (step 5).
HELD_OUT = 'demo_7'
#: Observed fractions of the held-out motion the summary reports the remaining path at.
FOLLOW_AT = (0.3, 0.6)


def parse_args(argv):
    ap = argparse.ArgumentParser(prog='pipeline_demo',
                                 description=__doc__.strip().splitlines()[0])
    ap.add_argument('--out', type=Path, default=Path('out'),
                    help='output directory (model, figure, logs)')
    ap.add_argument('--rate', type=float, default=2.0, help='replay speed factor')
    ap.add_argument('--n-rbf', type=int, default=None,
                    help="override the learner config's basis size")
    ap.add_argument('--timeout', type=float, default=180.0, help='seconds allowed for training')
    return ap.parse_args(argv)


def run_pipeline(args, node):
    """Step 1-5 with ``node`` (an rclpy node) as the client; a dict of what came out."""
    from msg_adapters.arrays import path_to_arrays
    from msg_adapters.bags import find_bags
    from msg_adapters.ros import pose_stamped_msg
    from nav_msgs.msg import Path as PathMsg
    from nav_msgs.srv import GetPlan
    from tp_promp_ros.datasets.sample_bags import DEMO_BAGS
    from tp_promp_ros.datasets.sample_bags import OBJECT_BAG
    from tp_promp_ros.share import config_file
    from tp_promp_ros.testing.client import call
    from tp_promp_ros.testing.client import Collector
    from tp_promp_ros.testing.client import spin_until
    from tp_promp_ros.testing.following import bags_but
    from tp_promp_ros.testing.following import replay_followed
    from tp_promp_ros.testing.launch import NodeProcess
    from tp_promp_ros.testing.launch import start_node

    model = (args.out / 'model.npz').resolve()
    training = bags_but(find_bags(DEMO_BAGS), DEMO_BAGS / HELD_OUT, args.out / 'training_bags')
    learner_args = [
        '-m', 'tp_promp_ros.nodes.learner_node', '--ros-args', '--params-file',
        str(config_file('learner.yaml')), '-p', f'bag_path:={training}', '-p',
        f'model_path:={model}'
    ]
    if args.n_rbf is not None:
        learner_args += ['-p', f'n_rbf:={args.n_rbf}']
    procs = []
    try:
        t0 = time.monotonic()
        learner, ready = start_node(learner_args, timeout=args.timeout)
        procs.append(learner)
        if ready.split()[2] != 'trained:':
            raise RuntimeError(f'learner did not train: {ready}\n{learner.output}')
        train_s = time.monotonic() - t0
        # The replayed scene stays put once the bag ends: let its poses count as current for the
        # ~/condition call.
        predictor, _ = start_node([
            '-m', 'tp_promp_ros.nodes.predictor_node', '--ros-args', '--params-file',
            str(config_file('predictor.yaml')), '-p', f'model_path:={model}', '-p',
            f'pose_timeout:={POSE_TIMEOUT}', '-p', 'observed_topic:=/gripper/pose'
        ])
        procs.append(predictor)
        paths = Collector(node, PathMsg, '/predictor_node/path')
        paths.wait_publisher()

        replay = NodeProcess(
            ['-m', 'tp_promp_ros.nodes.bag_replay',
             str(OBJECT_BAG), '--rate',
             str(args.rate)])
        procs.append(replay)
        spin_until(node, lambda: replay.lines_matching('^DONE') or not replay.alive(), 60.0,
                   'the replay')
        spin_until(node, lambda: len(paths.messages) >= 1, 5.0, 'a path from the predictor')
        streamed = [path_to_arrays(p)[1] for p in paths.messages]

        goal = streamed[-1][-1] + GOAL_SHIFT
        request = GetPlan.Request(goal=pose_stamped_msg(goal, (0.0, 0.0, 0.0, 1.0), 'world', 0),
                                  tolerance=GOAL_STD)
        plan = path_to_arrays(call(node, GetPlan, '/predictor_node/condition', request).plan)[1]
        if len(plan) == 0:
            raise RuntimeError(f'~/condition returned an empty plan:\n{predictor.output}')
        return {
            'model': model,
            'train_s': train_s,
            'streamed': streamed,
            'plan': plan,
            'goal': goal,
            'followed': replay_followed(node, DEMO_BAGS / HELD_OUT, paths, args.rate),
            'learner_log': learner.output
        }
    finally:
        for proc in reversed(procs):
            proc.stop()


def nearest_updates(updates):
    """Return the index of the update nearest each of FOLLOW_AT (by its true phase)."""
    return [int(np.argmin([abs(u.true_phase - f) for u in updates])) for f in FOLLOW_AT]


def plot(path, demos, scenes, streamed, plan, goal, followed):
    """
    Plot the top view and the height over the path, and the top view of the followed demo.

    Top view: x up, y left, as seen from above with the robot at the bottom.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (top, side, follows) = plt.subplots(1, 3, figsize=(15.0, 4.4),
                                             gridspec_kw={'width_ratios': [1.0, 1.25, 1.0]})
    truth = followed['truth']
    follows.plot(truth[:, 1], truth[:, 0], color='k', lw=1.6, label=f'{HELD_OUT} (held out)')
    follows.plot(followed['static'][:, 1], followed['static'][:, 0], color='0.5', lw=1.4,
                 ls='--', label='~/path, the scene alone')
    for k, colour in zip(nearest_updates(followed['updates']), ('tab:orange', 'tab:blue')):
        xyz, at = followed['paths'][k], followed['updates'][k].true_phase
        follows.plot(xyz[:, 1], xyz[:, 0], color=colour, lw=1.8,
                     label=f'~/path followed, at {100 * at:.0f} %')
        follows.plot(xyz[0, 1], xyz[0, 0], 'o', color=colour, ms=5, mec='k', mew=0.5)
    follows.set(xlabel='y [m] (left)', ylabel='x [m] (forward)', title='following a motion')
    follows.invert_xaxis()
    follows.set_aspect('equal', adjustable='datalim')
    follows.legend(fontsize=7, loc='upper right')
    for i, d in enumerate(demos):
        label = 'demonstrations (bags)' if i == 0 else None
        top.plot(d.states[:, 1], d.states[:, 0], color='0.6', lw=0.8, alpha=0.6, label=label)
        side.plot(d.phase, d.states[:, 2], color='0.6', lw=0.8, alpha=0.6, label=label)
    colours = plt.cm.viridis(np.linspace(0.1, 0.85, len(streamed)))
    for i, (xyz, colour) in enumerate(zip(streamed, colours)):
        top.plot(xyz[:, 1], xyz[:, 0], color=colour, lw=1.6, label=f'~/path, scene {i + 1}')
        side.plot(np.linspace(0, 1, len(xyz)), xyz[:, 2], color=colour, lw=1.6)
    for scene in scenes:
        for name, marker in (('object_a', 's'), ('object_b', 'D')):
            top.plot(scene[name].b[1], scene[name].b[0], marker,
                     color='tab:green' if marker == 's' else 'tab:purple', ms=6, mec='k', mew=0.5,
                     alpha=0.7)
    top.plot(plan[:, 1], plan[:, 0], color='tab:red', lw=2.0, ls='--', label='~/condition plan')
    side.plot(np.linspace(0, 1, len(plan)), plan[:, 2], color='tab:red', lw=2.0, ls='--')
    top.plot(goal[1], goal[0], '*', color='tab:red', ms=13, mec='k', label='goal via-point')
    side.plot(1.0, goal[2], '*', color='tab:red', ms=13, mec='k')
    top.set(xlabel='y [m] (left)', ylabel='x [m] (forward)',
            title='top view (squares: object_a, diamonds: object_b)')
    top.invert_xaxis()
    top.set_aspect('equal', adjustable='datalim')
    side.set(xlabel='phase', ylabel='z [m]', title='height')
    side.legend(*top.get_legend_handles_labels(), fontsize=7, loc='upper right')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    args.out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_LOG_DIR', str((args.out / 'ros_log').resolve()))
    from msg_adapters.bags import find_bags
    from msg_adapters.bags import read_demo_bag
    import rclpy
    from tp_promp_ros.datasets.sample_bags import DEMO_BAGS
    from tp_promp_ros.datasets.sample_bags import GRIPPER_TOPIC
    from tp_promp_ros.datasets.sample_bags import OBJECT_BAG
    from tp_promp_ros.datasets.sample_bags import OBJECT_TOPICS
    from tp_promp_ros.nodes.training import TrainingConfig

    rclpy.init()
    node = rclpy.create_node('pipeline_demo')
    try:
        result = run_pipeline(args, node)
    except (RuntimeError, TimeoutError) as exc:
        print(f'pipeline_demo failed: {exc}', file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()

    threshold = TrainingConfig('', '').motion_threshold
    demos = [
        read_demo_bag(b, GRIPPER_TOPIC, OBJECT_TOPICS, threshold) for b in find_bags(DEMO_BAGS)
    ]
    scenes = _replayed_scenes(OBJECT_BAG)
    figure = args.out / FIGURE
    plot(figure, demos, scenes, result['streamed'], result['plan'], result['goal'],
         result['followed'])
    plan, goal, updates = result['plan'], result['goal'], result['followed']['updates']
    print(f'learner: {len(demos) - 1} demo bags -> {result["model"]} in '
          f'{result["train_s"]:.1f} s ({HELD_OUT} held out)')
    print(f'predictor: {len(result["streamed"])} paths for {len(scenes)} replayed scenes')
    print(
        f'condition: goal {GOAL_SHIFT * 1000} mm off the predicted end; plan ends '
        f'{np.linalg.norm(plan[-1] - goal) * 1000:.1f} mm from it, starts '
        f'{np.linalg.norm(plan[0] - result["streamed"][-1][0]) * 1000:.1f} mm from the streamed '
        "path's start"
    )
    at = '; '.join(f'at {100 * u.true_phase:.0f} % the rest {1e3 * u.rest:.1f} mm off (the scene '
                   f'alone {1e3 * u.rest_static:.1f} mm), the phase {u.phase_error:.3f} off'
                   for u in (updates[k] for k in nearest_updates(updates)))
    print(f'follow: {HELD_OUT} replayed, {len(updates)} remaining paths while it moved; {at}')
    print(f'figure: {figure}')
    return 0


def _replayed_scenes(bag):
    """Return the distinct object scenes of an object-pose bag in order (frame -> transform)."""
    from msg_adapters.arrays import pose_to_transform
    from msg_adapters.bags import TYPESTORE
    from rosbags.rosbag2 import Reader
    from tp_promp_ros.datasets.sample_bags import OBJECT_TOPICS

    frame_of = {t: f for f, t in OBJECT_TOPICS.items()}
    current, scenes = {}, []
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            current[frame_of[conn.topic]] = pose_to_transform(
                TYPESTORE.deserialize_cdr(raw, conn.msgtype))
            if len(current) == len(frame_of) and (not scenes or any(scenes[-1][f] != current[f]
                                                                    for f in current)):
                scenes.append(dict(current))
    return scenes


if __name__ == '__main__':
    sys.exit(main())
