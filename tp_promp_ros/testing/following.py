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
A recorded demo replayed into a following predictor, and what it published meanwhile.

Used by the pipeline demo and ``bench/bench_following.py`` (which also train on the other demo
bags, :func:`bags_but`); the scoring is :mod:`tp_promp_ros.evaluation.following`'s.
"""

from geometry_msgs.msg import PoseStamped
from msg_adapters.arrays import path_to_arrays, stamp_to_ns
import numpy as np
from std_msgs.msg import Float64MultiArray
from tp_promp_ros.evaluation.following import scored_updates

from .client import Collector, latched_reader, spin_for, spin_until
from .launch import NodeProcess


def bags_but(bags, held_out, folder):
    """Return ``folder`` (resolved), made, with a link to each of ``bags`` but ``held_out``."""
    folder.mkdir(parents=True, exist_ok=True)
    for bag in bags:
        link = folder / bag.name
        if bag.name != held_out.name and not link.is_symlink():
            link.symlink_to(bag.resolve())
    return folder.resolve()


def replay_followed(node, bag, paths, rate=1.0, gripper_topic='/gripper/pose',
                    predictor='/predictor_node'):
    """
    Replay ``bag`` into a running predictor that follows ``gripper_topic``; score its paths.

    ``paths``: a :class:`~.client.Collector` of the predictor's ``~/path``, made before.
    Returns a dict: ``truth`` the replayed gripper positions (n, 3) m, ``static`` the
    scene-only path published last before the motion (positions), ``paths`` the remaining
    paths' positions and ``updates`` their
    :class:`~tp_promp_ros.evaluation.following.Update` (the paths published while the recording
    moved).  RuntimeError if the predictor followed nothing.
    """
    sent, positions = [], []  # per gripper pose: (when it was published, stamp) ns, position m

    def on_gripper(msg, info):
        sent.append((info['source_timestamp'], stamp_to_ns(msg.header.stamp)))
        positions.append((msg.pose.position.x, msg.pose.position.y, msg.pose.position.z))

    sub = node.create_subscription(PoseStamped, gripper_topic, on_gripper, 1000)
    progress = Collector(node, Float64MultiArray, f'{predictor}/progress', latched_reader(1000))
    try:
        spin_until(node, lambda: node.count_publishers(f'{predictor}/progress') > 0, 10.0,
                   'the ~/progress publisher')
        begun, before = node.get_clock().now().nanoseconds, len(paths.messages)
        # the gripper waits for both subscriptions: the predictor's and this node's
        replay = NodeProcess(['-m', 'tp_promp_ros.nodes.bag_replay', str(bag), '--rate',
                              str(rate), '--wait-for', f'{gripper_topic}:2',
                              '--wait-subscribers', '20'])
        try:
            spin_until(node, lambda: replay.lines_matching('^DONE') or not replay.alive(), 60.0,
                       f'the replay of {bag}')
        finally:
            replay.stop()
        spin_for(node, 0.5)
    finally:
        node.destroy_subscription(sub)
        node.destroy_subscription(progress.sub)
    # the followed paths are stamped with the node clock, the scene-only ones with object stamps
    new = [path_to_arrays(p)[:2] for p in paths.messages[before:]]
    is_followed = [stamps[0] >= begun for stamps, _ in new]
    seen = [tuple(m.data[:2]) for m in progress.messages if len(m.data)]
    first = is_followed.index(True) if True in is_followed else 0  # 0: no scene-only before
    if not first or len(seen) != sum(is_followed):
        raise RuntimeError(f'the predictor did not follow {bag}: {sum(is_followed)} paths, '
                           f'{len(seen)} progress messages')
    static = new[first - 1][1]
    followed = [path for path, f in zip(new, is_followed) if f]
    truth = np.array(positions)
    return {'truth': truth, 'static': static, 'paths': [p for _, p in followed],
            'updates': scored_updates(sent, followed, seen, truth, static)}
