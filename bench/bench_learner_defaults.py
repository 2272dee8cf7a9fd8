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
The learner's defaults on realistic recordings: old, new (auto) and the best fixed configuration.

    .venv/bin/python bench/bench_learner_defaults.py [--splits 20] [--ros-splits 2] [--seed 1000]
                                                     [--tasks pick_place shooting sweeping pouring]

Data: datasets/realistic.py, as a motion tracker's time-aligned export gives
them (20 - 40 samples at one 10 - 15 Hz rate, runs of equal stamps, little
rest, tracker noise).  Split s of a task is realistic_split(task, seed + s):
6 training recordings and 5 held-out test recordings, each with its
noise-free truth.  Error (mm): the mean position distance of the predicted
mean for a test recording's tracked object poses to its truth, at 101 phases
evenly spaced over both, averaged over the test recordings and the splits;
the truth on the recorded clock (the recording's own stamps, as the user has
the held-out demo) and on the true clock (the instants the samples were
taken, which the export's stamps warp), a table each
(evaluation/learner_defaults.py).

Through the core (on the recordings as the learner reads them with its defaults:
positions only):
  old defaults   the learner's former defaults (TrainingConfig(auto=False)):
                 its preprocessing pipeline (today's), own object frames, n_rbf 21;
  new defaults   the learner's defaults: auto, TPProMP.fit_auto over the learner's
                 pipeline with cropping / DTW alignment on or off x frame set x n_rbf,
                 the simplest candidate within auto_margin paired standard errors of
                 the lowest mean (bench_selection_rule.py compares margins);
  best fixed     exhaustive validation: every candidate of that grid used as fixed
                 settings and scored on the test recordings; the one with the lowest
                 mean error over the task's splits (an oracle: it has seen the tests).
Through the ROS pipeline, on the first --ros-splits splits: the training
recordings as bags -> learner_node (default parameters; old defaults:
-p auto:=false) -> predictor_node (n_points 101) -> the test scenes' object
poses published -> ~/path, scored against the truth.  Training time: fit (core)
and learner start to READY (ROS), mean per split.

Budget (issue 10): fit_auto on 6 demos x 23 samples x 2 objects (realistic
pick-and-place, 23 distinct stamps each, no rest) in at most 10 s on one core;
printed with the ratio to one fit of the old defaults in the same process.
"""

import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# before numpy loads: OpenBLAS reads its thread count once, when numpy imports it
from tp_promp_ros import single_blas_thread  # noqa: E402,F401,I100
import numpy as np  # noqa: E402,I100

TASKS = ('pick_place', 'shooting', 'sweeping', 'pouring')
N_TRAIN, N_TEST = 6, 5
BUDGET_S = 10.0
#: The defaults' target: mean held-out error at most this times the best fixed configuration's.
DEFAULTS_LIMIT = 1.1
#: Object names of each task's recordings, in model order.
OBJECTS = {'pick_place': ('object_a', 'object_b'), 'shooting': ('puck', 'net'),
           'sweeping': ('item', 'dustpan'), 'pouring': ('pitcher', 'cup')}


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--splits', type=int, default=20,
                    help='splits per task through the core (default 20)')
    ap.add_argument('--ros-splits', type=int, default=2,
                    help='of those, through learner_node (default 2; 0 = none)')
    ap.add_argument('--seed', type=int, default=1000,
                    help='seed of the first split (default 1000)')
    ap.add_argument('--tasks', nargs='+', choices=TASKS, default=list(TASKS))
    return ap.parse_args(argv)


def learner_config(**changes):
    from tp_promp_ros.nodes.training import TrainingConfig
    return TrainingConfig('', '', **changes)


def as_read(recording):
    """
    Return a recording as the learner reads it with its defaults.

    Positions only (orientation false), stamps merged.
    """
    from tp_promp_ros.core.demos import Demo
    return Demo(recording.times, recording.states[:, :3], dict(recording.frames), recording.name)


def fit_new_defaults(demos, **fit_options):
    """
    Fit the learner's new defaults (auto) on demos: (model, seconds, what auto chose).

    TPProMP.fit_auto over the learner's pipeline, its poly_order and auto_margin;
    fit_options (n_components ...) go to every fit.
    """
    from tp_promp_ros.core.auto import fit_auto
    from tp_promp_ros.core.tppromp import TPProMP
    from tp_promp_ros.evaluation.learner_defaults import configurations

    new = learner_config()
    t0 = time.perf_counter()
    model, _ = fit_auto(TPProMP, demos, pipelines=configurations(new.pipeline())[0],
                        poly_order=new.poly_order, margin=new.auto_margin, **fit_options)
    seconds = time.perf_counter() - t0
    c = model.summary['auto']['chosen']
    return model, seconds, f'{c["preprocessing"]} / {c["frames"]} / {c["n_rbf"]}'


def core_split(task, split):
    """
    Old defaults, new defaults and every fixed configuration on one split.

    Returns errors (m) and fit times (s).
    """
    from tp_promp_ros.core.auto import preprocess
    from tp_promp_ros.core.tppromp import TPProMP
    from tp_promp_ros.evaluation.learner_defaults import fixed_errors, recording_errors

    demos = [as_read(r) for r in split.train]
    old, new = learner_config(auto=False), learner_config()
    t0 = time.perf_counter()
    old_model = TPProMP.fit(preprocess(old.pipeline(), demos)[0], basis=old.basis(),
                            frames=old.frame_set())
    old_s = time.perf_counter() - t0
    new_model, new_s, chosen = fit_new_defaults(demos)
    return {'old': recording_errors(old_model, split.test),
            'new': recording_errors(new_model, split.test),
            'old_s': old_s, 'new_s': new_s, 'chosen': chosen,
            'fixed': fixed_errors(demos, split.test, new.pipeline())}


class RosPipeline:
    """
    learner_node and predictor_node as processes.

    This process publishes the object poses and collects the paths.
    """

    def __init__(self):
        import rclpy
        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node('bench_learner_defaults')

    def close(self):
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    def train(self, bags, model, objects, extra=()):
        """Seconds from learner start to READY; raises if it did not train."""
        from tp_promp_ros.testing.launch import start_node
        args = ['-m', 'tp_promp_ros.nodes.learner_node', '--ros-args',
                '-p', f'bag_path:={bags}',
                '-p', f'model_path:={model}', '-p', f'objects:=[{", ".join(objects)}]', *extra]
        t0 = time.monotonic()
        proc, ready = start_node(args, timeout=600.0)
        seconds = time.monotonic() - t0
        proc.stop()
        if ' trained: ' not in ready:
            raise RuntimeError(f'learner did not train: {ready}\n{proc.output}')
        return seconds

    def paths(self, model, scenes):
        """
        Return the predictor's ~/path (positions (101, 3)) for each scene.

        scenes: object -> RigidTransform, one dict per scene.
        """
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg

        from msg_adapters.arrays import path_to_arrays
        from msg_adapters.ros import pose_stamped_msg
        from tp_promp_ros.testing.client import Collector, spin_for, spin_until, wait_matched
        from tp_promp_ros.testing.launch import start_node

        proc, _ = start_node(['-m', 'tp_promp_ros.nodes.predictor_node', '--ros-args',
                              '-p', f'model_path:={model}',
                              '-p', 'model_topic:=/bench_learner_defaults/none',
                              '-p', 'n_points:=101', '-p', 'pose_timeout:=5.0'], timeout=60.0)
        pubs = {o: self.node.create_publisher(PoseStamped, f'/{o}/pose', 10) for o in scenes[0]}
        try:
            collector = Collector(self.node, PathMsg, '/predictor_node/path')
            collector.wait_publisher()
            for pub in pubs.values():
                wait_matched(self.node, pub)
            out = []
            for scene in scenes:
                collector.clear()
                for obj, pose in scene.items():
                    pubs[obj].publish(pose_stamped_msg(pose.b, pose.quaternion, 'world',
                                                       time.time_ns()))
                # the predictor republishes as each object's pose arrives: keep the path once
                # both are in
                spin_until(self.node, lambda: len(collector.messages) >= 1, 10.0, 'a path')
                spin_for(self.node, 0.5)
                out.append(path_to_arrays(collector.messages[-1])[1])
            return out
        finally:
            for pub in pubs.values():
                self.node.destroy_publisher(pub)
            proc.stop()


def ros_split(ros, task, split, folder):
    """
    Errors (m) and learner times (s) of the old and new defaults.

    Both run through learner_node and predictor_node.
    """
    from tp_promp_ros.datasets.realistic import write_recording_bags
    from tp_promp_ros.evaluation.learner_defaults import CLOCKS, path_error, truth_of

    bags = folder / 'bags'
    write_recording_bags(split.train, bags)
    scenes = [r.frames for r in split.test]
    out = {}
    for key, extra in (('old', ('-p', 'auto:=false')), ('new', ())):
        model = folder / f'{key}.npz'
        out[f'{key}_s'] = ros.train(bags, model, OBJECTS[task], extra)
        paths = ros.paths(model, scenes)
        out[key] = {clock: float(np.mean([path_error(p, truth_of(r, clock))
                                          for p, r in zip(paths, split.test)]))
                    for clock in CLOCKS}
    return out


def budget():
    """(fit_auto seconds, one old-defaults fit seconds) on 6 demos x 23 samples x 2 objects."""
    from dataclasses import replace

    from tp_promp_ros.core.auto import fit_auto, preprocess
    from tp_promp_ros.core.tppromp import TPProMP
    from tp_promp_ros.datasets.realistic import REALISTIC, realistic_recordings
    from tp_promp_ros.evaluation.learner_defaults import configurations

    config = replace(REALISTIC, samples=(23, 23), max_rest=0.0, stamp_warp=0.0)
    demos = [r.demo() for r in realistic_recordings('pick_place', N_TRAIN, seed=7, config=config)]
    old, new = learner_config(auto=False), learner_config()
    t0 = time.perf_counter()
    TPProMP.fit(preprocess(old.pipeline(), demos)[0], basis=old.basis())
    t1 = time.perf_counter()
    fit_auto(TPProMP, demos, pipelines=configurations(new.pipeline())[0])
    t2 = time.perf_counter()
    return t2 - t1, t1 - t0, [len(d.times) for d in demos]


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from tp_promp_ros.datasets.realistic import realistic_split
    from tp_promp_ros.evaluation.learner_defaults import CLOCKS, best_fixed

    auto_s, base_s, samples = budget()
    print(f'budget: fit_auto on {N_TRAIN} demos x {samples} samples x 2 objects: {auto_s:.2f} s '
          f'(budget {BUDGET_S:g} s: {"PASS" if auto_s <= BUDGET_S else "MISS"}); '
          f'one old-defaults fit {base_s:.3f} s, ratio {auto_s / base_s:.0f}x', flush=True)
    core, ros_rows = {}, {}
    ros = None
    if args.ros_splits:
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        ros = RosPipeline()
    try:
        for task in args.tasks:
            rows, ros_runs = [], []
            for s in range(args.splits):
                split = realistic_split(task, args.seed + s, N_TRAIN, N_TEST)
                rows.append(core_split(task, split))
                r = rows[-1]
                print(f'{task} split {s}: old {1e3 * r["old"]["true"]:.1f} mm, '
                      f'new {1e3 * r["new"]["true"]:.1f} mm '
                      f'(true clock; chose {r["chosen"]}, {r["new_s"]:.1f} s)', flush=True)
                if s < args.ros_splits:
                    with tempfile.TemporaryDirectory() as tmp:
                        ros_runs.append(ros_split(ros, task, split, Path(tmp)))
                    q = ros_runs[-1]
                    print(f'{task} split {s} via learner_node: '
                          f'old {1e3 * q["old"]["true"]:.1f} mm ({q["old_s"]:.1f} s), '
                          f'new {1e3 * q["new"]["true"]:.1f} mm ({q["new_s"]:.1f} s)', flush=True)
            core[task] = rows
            ros_rows[task] = ros_runs
    finally:
        if ros is not None:
            ros.close()

    def mean(rows, key, clock=None):
        return float(np.mean([r[key] if clock is None else r[key][clock] for r in rows]))

    def ratio(new, base):
        """Return mean(new) / mean(base) +- the standard error of the paired split differences."""
        new, base = np.asarray(new), np.asarray(base)
        se = (new - base).std(ddof=1) / np.sqrt(new.size) if new.size > 1 else np.nan
        return f'{new.mean() / base.mean():.3f} +- {se / base.mean():.3f}'

    for clock in CLOCKS:
        print()
        print(f'core, {args.splits} splits per task; error (mm) against the truth on the {clock} '
              f'clock, mean over splits of {N_TEST} test recordings; ratios +- the standard '
              'error of the paired split differences; fit time (s) per split:')
        print()
        print('| task | old defaults | new defaults (auto) | best fixed configuration '
              '| new / best | new / old | fit old / new [s] |')
        print('|---|---:|---:|---|---:|---:|---:|')
        worst = 0.0
        for task, rows in core.items():
            best, best_err = best_fixed([r['fixed'] for r in rows], clock)
            old, new = ([r[key][clock] for r in rows] for key in ('old', 'new'))
            worst = max(worst, float(np.mean(new)) / best_err)
            print(f'| {task} | {1e3 * np.mean(old):.1f} | {1e3 * np.mean(new):.1f} '
                  f'| {1e3 * best_err:.1f} ({best.label}) '
                  f'| {ratio(new, [r["fixed"][best][clock] for r in rows])} | {ratio(new, old)} '
                  f'| {mean(rows, "old_s"):.2f} / {mean(rows, "new_s"):.2f} |')
        verdict = 'PASS' if worst <= DEFAULTS_LIMIT else 'MISS'
        print(f'\nnew defaults within {DEFAULTS_LIMIT:g} x the best fixed configuration on every '
              f'task ({clock} clock): worst {worst:.3f}, {verdict}')
    if args.ros_splits:
        print()
        print(f'ROS pipeline (bags -> learner_node -> predictor_node ~/path), '
              f'{args.ros_splits} splits per task; '
              f'error (mm) on the recorded / true clock; learner start to READY (s):')
        print()
        print('| task | old defaults | new defaults (auto) | new / old | learner old / new [s] |')
        print('|---|---:|---:|---:|---:|')
        for task, runs in ros_rows.items():
            old, new = ({c: mean(runs, key, c) for c in CLOCKS} for key in ('old', 'new'))
            print(f'| {task} | {1e3 * old["recorded"]:.1f} / {1e3 * old["true"]:.1f} '
                  f'| {1e3 * new["recorded"]:.1f} / {1e3 * new["true"]:.1f} '
                  f'| {new["recorded"] / old["recorded"]:.3f} / {new["true"] / old["true"]:.3f} '
                  f'| {mean(runs, "old_s"):.1f} / {mean(runs, "new_s"):.1f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
