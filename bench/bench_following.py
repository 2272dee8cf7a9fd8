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
Following an observed motion through the ROS nodes with their defaults, against the core.

    .venv/bin/python bench/bench_following.py [--bags DIR] [--out DIR] [--fractions 0.3 0.5]

Each bag of ``--bags`` (default: the embedded sample demos) is held out in turn.  The learner's
training (``train()``, its defaults) fits the others; ``predictor_node`` is started on that
model with its defaults and ``observed_topic:=/gripper/pose``; the held-out bag is replayed
into it in real time (``bag_replay``).  Counted: the motions the predictor started and why it
stopped following.  Each remaining path it published is scored against the recording
(:func:`tp_promp_ros.evaluation.following.scored_updates`), and the one nearest each observed
fraction is kept.  The core on the same model and demo: ``model.observe`` on the demo's
samples up to that fraction, scored as ``tp-promp evaluate --observe`` scores it
(:func:`tp_promp_ros.evaluation.online.observe_split`).  Prints per bag and fraction, then
the ratios of the means over the bags (observed / scene alone) for both.
"""

import argparse
import os
from pathlib import Path
import sys
import tempfile

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros import single_blas_thread  # noqa: E402,F401,I100
import numpy as np  # noqa: E402,I100

FRACTIONS = (0.3, 0.5)


def follow(node, model, bag):
    """
    Replay ``bag`` into a new following predictor on ``model``: its log and what it published.

    (log, :func:`~tp_promp_ros.testing.following.replay_followed`'s dict).
    """
    from nav_msgs.msg import Path as PathMsg
    from tp_promp_ros.testing.client import Collector, latched_reader
    from tp_promp_ros.testing.following import replay_followed
    from tp_promp_ros.testing.launch import start_node

    predictor, _ = start_node(['-m', 'tp_promp_ros.nodes.predictor_node', '--ros-args', '-p',
                               f'model_path:={model}', '-p', 'observed_topic:=/gripper/pose'])
    paths = Collector(node, PathMsg, '/predictor_node/path', latched_reader(1000))
    try:
        paths.wait_publisher()
        followed = replay_followed(node, bag, paths)
    finally:
        node.destroy_subscription(paths.sub)
        predictor.stop()
    return predictor.output, followed


def core_rows(model, demo, fractions):
    """
    Return (rest, rest static, end, end static, phase error) per fraction: the core's.

    :func:`~tp_promp_ros.evaluation.online.observe_split`, the scoring of ``tp-promp evaluate
    --observe``, with ``demo`` as the test and its truth.
    """
    from tp_promp_ros.core.observe import ERROR_PHASES
    from tp_promp_ros.evaluation.online import observe_split
    from tp_promp_ros.evaluation.protocol import Split

    split = Split(0, (), demo, demo, demo)
    return [(rest_o, rest_s, end_o, end_s, phase_error)
            for (rest_s, rest_o), (end_s, end_o), phase_error, *_ in
            observe_split(model, split, fractions, ERROR_PHASES)]


def main():
    from msg_adapters.bags import find_bags, read_demo_bag
    import rclpy
    from tp_promp_ros.core.model_file import load_model
    from tp_promp_ros.core.tppromp import TPProMP
    from tp_promp_ros.datasets.sample_bags import DEMO_BAGS, GRIPPER_TOPIC, OBJECT_TOPICS
    from tp_promp_ros.nodes.training import TrainingConfig, train
    from tp_promp_ros.testing.following import bags_but

    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--bags', type=Path, default=DEMO_BAGS)
    ap.add_argument('--out', type=Path, default=None, help='models (default: a temporary dir)')
    ap.add_argument('--fractions', type=float, nargs='+', default=FRACTIONS)
    args = ap.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    out = args.out or Path(tempfile.mkdtemp(prefix='bench_following_'))
    bags = find_bags(args.bags)
    rclpy.init()
    node = rclpy.create_node('bench_following')
    node_rows, core = [], []
    try:
        for held in bags:
            train_dir = bags_but(bags, held, out / held.name / 'bags')
            model_path = out / held.name / 'model.npz'
            train(TrainingConfig(bag_path=str(train_dir), model_path=str(model_path)))
            model = load_model(model_path, TPProMP)
            log, followed = follow(node, model_path, held)
            demo = read_demo_bag(held, GRIPPER_TOPIC, OBJECT_TOPICS,
                                 TrainingConfig('', '').motion_threshold)
            lines = log.splitlines()
            started = sum('gripper motion started' in line for line in lines)
            ended = [line.split(']: ', 1)[-1] for line in lines if 'followed no more' in line]
            updates = followed['updates']
            print(f'{held.name}: {len(followed["truth"])} gripper poses replayed, {started} '
                  f'motion(s) started, {len(ended)} ended by a change, {len(updates)} remaining '
                  'paths scored', flush=True)
            for line in ended[:3]:
                print(f'    {line}')
            for f, c in zip(args.fractions, core_rows(model, demo, args.fractions)):
                near = min(updates, key=lambda u: abs(u.true_phase - f), default=None)
                if near is None or abs(near.true_phase - f) > 0.1:
                    print(f'  {100 * f:.0f} %: no remaining path within 0.1 of it')
                    continue
                node_rows.append((f, near.rest, near.rest_static, near.end, near.end_static,
                                  near.phase_error))
                core.append((f, *c))
                print(f'  {100 * f:.0f} %: node (at {near.true_phase:.2f}) rest '
                      f'{1e3 * near.rest:.1f} / {1e3 * near.rest_static:.1f} mm, end '
                      f'{1e3 * near.end:.1f} / {1e3 * near.end_static:.1f} mm, phase error '
                      f'{near.phase_error:.3f}; core rest {1e3 * c[0]:.1f} / {1e3 * c[1]:.1f} mm, '
                      f'end {1e3 * c[2]:.1f} / {1e3 * c[3]:.1f} mm, phase error {c[4]:.3f}')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print('\n| path | observed | bags | rest ratio | end ratio | phase error |')
    print('|---|---:|---:|---:|---:|---:|')
    for name, rows in (('node', np.array(node_rows)), ('core', np.array(core))):
        for f in args.fractions:
            r = rows[rows[:, 0] == f] if len(rows) else rows
            if not len(r):
                continue
            rest, end = r[:, 1].mean() / r[:, 2].mean(), r[:, 3].mean() / r[:, 4].mean()
            print(f'| {name} | {100 * f:.0f} % | {len(r)} | {rest:.2f}x | {end:.2f}x '
                  f'| {r[:, 5].mean():.3f} |')


if __name__ == '__main__':
    main()
