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
The learner's responsiveness while it trains: parameter gets during training against idle.

    .venv/bin/python bench/bench_learner_responsive.py [--task shooting] [--demos 50] [--seed 1]
        [--period 0.2] [--runs 1]

Realistic recordings of the task (``datasets/realistic.py``) are written as bags and
``learner_node`` is started on them as a process with its default parameters (its console
script when installed, else ``python -m``): it trains at start-up.  This process sends a
``get_parameters`` call every ``--period`` s until READY, then as many after it (the node idle),
and prints the time from start to READY, the load, and per phase the median and largest answer
time (ms) and their ratios to idle, and how many gets went unanswered (counted as infinite) and
which (the phase and the get's number in it: #0 is the first call after ``wait_for_service``).
"""

import argparse
import math
import os
from pathlib import Path
import shutil
import statistics
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros.datasets.realistic import realistic_recordings  # noqa: E402,I100
from tp_promp_ros.datasets.realistic import REALISTIC_TASKS  # noqa: E402
from tp_promp_ros.datasets.realistic import write_recording_bags  # noqa: E402
from tp_promp_ros.testing.launch import NodeProcess  # noqa: E402

#: Longest wait for one answer, and for READY (s).
ANSWER_TIMEOUT_S, READY_TIMEOUT_S = 5.0, 300.0


def answer_times(node, client, period, count=None, until=None):
    """Send a get every ``period`` s, ``count`` times or until ``until()``; answer times (s)."""
    import rclpy
    from rcl_interfaces.srv import GetParameters

    out = []
    while (count is None or len(out) < count) and not (until and until()):
        began = time.monotonic()
        future = client.call_async(GetParameters.Request(names=['n_rbf']))
        rclpy.spin_until_future_complete(node, future, timeout_sec=ANSWER_TIMEOUT_S)
        out.append(time.monotonic() - began if future.done() else float('inf'))
        time.sleep(period)
    return out


def one_run(bags, objects, period):
    """Start the learner on ``bags``; (seconds to READY, load at READY, training gets, idle)."""
    from rcl_interfaces.srv import GetParameters
    import rclpy

    script = shutil.which('learner_node', path=str(Path(sys.executable).parent))
    args = ['-m', 'tp_promp_ros.nodes.learner_node'] if script is None else []
    with tempfile.TemporaryDirectory() as tmp:
        rclpy.init()
        node = rclpy.create_node('bench_learner_responsive')
        client = node.create_client(GetParameters, '/learner_node/get_parameters')
        began = time.monotonic()
        proc = NodeProcess([*args, '--ros-args', '-p', f'bag_path:={bags}',
                            '-p', f'model_path:={Path(tmp) / "model.npz"}',
                            '-p', f'objects:=[{", ".join(objects)}]'],
                           executable=script or sys.executable)
        try:
            if not client.wait_for_service(timeout_sec=30.0):
                raise SystemExit(f'no learner_node service within 30 s:\n{proc.output}')
            training = answer_times(node, client, period,
                                    until=lambda: proc.lines_matching('^READY')
                                    or not proc.alive())  # wait_for below says why
            proc.wait_for('^READY', timeout=READY_TIMEOUT_S)
            ready_s, load = time.monotonic() - began, os.getloadavg()[0]
            idle = answer_times(node, client, period, len(training))
        finally:
            proc.stop()
            node.destroy_node()
            rclpy.try_shutdown()
    return ready_s, load, training, idle


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--task', default='shooting', choices=REALISTIC_TASKS)
    ap.add_argument('--demos', type=int, default=50)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--period', type=float, default=0.2, help='s between gets')
    ap.add_argument('--runs', type=int, default=1)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bags = Path(tmp) / 'bags'
        recordings = realistic_recordings(args.task, args.demos, seed=args.seed)
        write_recording_bags(recordings, bags)
        for run in range(args.runs):
            ready_s, load, training, idle = one_run(bags, list(recordings[0].frames), args.period)
            (tm, tx), (im, ix) = ((1e3 * statistics.median(g), 1e3 * max(g))
                                  for g in (training, idle))
            lost = [f'{phase} #{k}' for phase, gets in (('training', training), ('idle', idle))
                    for k, g in enumerate(gets) if math.isinf(g)]
            print(f'run {run}: {args.demos} {args.task} bags, READY after {ready_s:.1f} s '
                  f'(load {load:.1f}); {len(training)} gets while training: median {tm:.1f} ms, '
                  f'max {tx:.1f} ms; idle: median {im:.1f} ms, max {ix:.1f} ms; ratios '
                  f'{tm / im:.2f}x / {tx / ix:.2f}x; unanswered within {ANSWER_TIMEOUT_S:g} s: '
                  f'{len(lost)}{" (" + ", ".join(lost) + ")" if lost else ""}', flush=True)


if __name__ == '__main__':
    main()
