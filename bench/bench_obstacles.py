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
Obstacle-aware prediction on the reaching task (issue 7).

Collisions, clearance and latency, plain vs aware.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_obstacles.py [--seeds 5] [--n-demos 20]
    [--repeats 200]

Per seed: ``n_demos`` reaching demos (synthetic_reaching: obstacles on the
29-position grid, passed on the left or the right depending on where they
stand) train two models, the 2-mode mixture of both strategies and a
1-mode model of the left detours only.  In the nominal scene, for each of the
29 grid obstacles (sphere, radius 0.04 m, at hand height) the plain
prediction (most probable mode, 101 phases) is compared with the obstacle-
aware one (core.obstacles.avoid_obstacles, default margin 0.02 m, level 0.05,
max_sigma 3):
  collisions   grid positions where the predicted mean enters the sphere;
  infeasible   positions reported as impossible within the learned variability (no path returned);
  clearance    mean over positions of the mean path's minimum distance to the sphere's surface (m),
               over all positions (plain) and over the returned paths (aware);
  >= margin    returned paths whose minimum clearance is >= margin;
  p_collision  mean of the slab bound on the per-phase collision probability (max over phases);
  mode switch  positions where the aware prediction follows another mode than the plain one.
Latency: median / p95 over ``repeats`` calls, 2-mode model of seed 0, nominal
scene, 101 phases: plain TPProMP.predict vs avoid_obstacles + predict with 5
obstacles (a pushed, feasible set) and with 5 obstacles far from every demo.
"""

import argparse
from pathlib import Path
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros.core.basis import Basis  # noqa: E402
from tp_promp_ros.core.obstacles import avoid_obstacles  # noqa: E402
from tp_promp_ros.core.obstacles import AvoidanceConfig  # noqa: E402
from tp_promp_ros.core.obstacles import clearance  # noqa: E402
from tp_promp_ros.core.obstacles import CLEARANCE_TOL  # noqa: E402
from tp_promp_ros.core.obstacles import collision_probability  # noqa: E402
from tp_promp_ros.core.obstacles import InfeasibleObstacleError  # noqa: E402
from tp_promp_ros.core.obstacles import Obstacle  # noqa: E402
from tp_promp_ros.core.tppromp import TPProMP  # noqa: E402
from tp_promp_ros.datasets.synthetic_reaching import LEFT  # noqa: E402
from tp_promp_ros.datasets.synthetic_reaching import nominal_scene  # noqa: E402
from tp_promp_ros.datasets.synthetic_reaching import obstacle_grid  # noqa: E402
from tp_promp_ros.datasets.synthetic_reaching import REACHING  # noqa: E402
from tp_promp_ros.datasets.synthetic_reaching import reaching_with_truth  # noqa: E402

CONFIG = AvoidanceConfig()
PHASES = CONFIG.phases
#: Latency scene: five obstacles around the reach, some on a mode's path (metres, world).
FIVE = [(0.45, -0.10), (0.50, 0.125), (0.55, 0.0), (0.60, -0.15), (0.65, 0.10)]


def evaluate(model, scene):
    """
    Per grid obstacle.

    Plain and aware minimum clearance (m), max collision probability, mode switch.
    """
    rows = []
    first = int(np.argmax(model.mixture_weights))
    plain_mean, plain_cov = model.predict(scene, PHASES)
    for k, centre in enumerate(obstacle_grid()):
        obstacle = [Obstacle(centre, REACHING.obstacle_radius, name=f'grid_{k}')]
        row = {
            'plain': clearance(plain_mean, PHASES, obstacle, model.duration).min(),
            'p_plain': collision_probability(plain_mean, plain_cov, PHASES, obstacle,
                                             model.duration).max()
        }
        try:
            result = avoid_obstacles(model, scene, obstacle, CONFIG)
        except InfeasibleObstacleError:
            row['aware'] = None
        else:
            mean, cov = result.model.predict(scene, PHASES)
            row['aware'] = clearance(mean, PHASES, obstacle, model.duration).min()
            row['p_aware'] = collision_probability(mean, cov, PHASES, obstacle,
                                                   model.duration).max()
            row['switch'] = result.chosen != first
        rows.append(row)
    return rows


def summary(name, rows):
    n = len(rows)
    returned = [r for r in rows if r['aware'] is not None]
    plain = np.array([r['plain'] for r in rows])
    aware = np.array([r['aware'] for r in returned])
    print(
        f'{name:<28} {np.sum(plain < 0):>4}/{n} {np.sum(aware < 0):>4}/{len(returned):<4} '
        f'{n - len(returned):>6} '
        f'{plain.mean():>+9.4f} {aware.mean():>+9.4f} '
        f'{np.sum(aware >= CONFIG.margin - CLEARANCE_TOL):>5}/{len(returned):<4}'
        f' {np.mean([r["p_plain"] for r in rows]):>7.3f} '
        f'{np.mean([r["p_aware"] for r in returned]):>7.3f}'
        f' {sum(r["switch"] for r in returned):>5}')


def latency(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return np.median(times) * 1e3, np.percentile(times, 95) * 1e3


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--seeds', type=int, default=5)
    parser.add_argument('--n-demos', type=int, default=20)
    parser.add_argument('--repeats', type=int, default=200)
    args = parser.parse_args()
    scene = nominal_scene()
    basis = Basis(n_rbf=8)
    print(
        f'reaching task, {args.seeds} seeds x 29 grid obstacles (radius '
        f'{REACHING.obstacle_radius} m); '
        f'margin {CONFIG.margin} m, level {CONFIG.level}, max_sigma {CONFIG.max_sigma}')
    print(f'{"":<28} {"collisions":^16} {"infeas":>6} {"clearance (m)":^19} {">= margin":>10} '
          f'{"p_collision":^15} {"mode":>5}')
    print(
        f'{"model":<28} {"plain":>6} {"aware":>9} {"":>6} {"plain":>9} {"aware":>9} {"aware":>10} '
        f'{"plain":>7} {"aware":>7} {"switch":>6}')
    mixtures, both, left = [], [], []
    for seed in range(args.seeds):
        demos = reaching_with_truth(args.n_demos, seed=seed)
        mixture = TPProMP.fit([d.demo for d in demos], basis=basis, n_components=2)
        single = TPProMP.fit([d.demo for d in demos if d.mode == LEFT], basis=basis)
        mixtures.append(mixture)
        both += evaluate(mixture, scene)
        left += evaluate(single, scene)
    summary('2 modes (left + right)', both)
    summary('1 mode (left detours only)', left)

    model = mixtures[0]
    five = [Obstacle([x, y, REACHING.hand_height], REACHING.obstacle_radius, name=f'o{i}')
            for i, (x, y) in enumerate(FIVE)]
    far = [Obstacle([x, y + 1.0, 1.0], REACHING.obstacle_radius) for x, y in FIVE]
    result = avoid_obstacles(model, scene, five, CONFIG)
    pushed = sum(len(m.via_points) for m in result.modes)
    mean, _ = result.model.predict(scene, PHASES)
    print(
        f'\nlatency, {len(PHASES)} phases, 2-mode model (seed 0), median / p95 over '
        f'{args.repeats} calls:'
    )
    for name, fn in (
        ('plain predict', lambda: model.predict(scene, PHASES)),
        ('5 obstacles, far: avoid + predict',
         lambda: avoid_obstacles(model, scene, far, CONFIG).model.predict(scene, PHASES)),
        ('5 obstacles, near: avoid + predict',
         lambda: avoid_obstacles(model, scene, five, CONFIG).model.predict(scene, PHASES))):
        med, p95 = latency(fn, args.repeats)
        print(f'  {name:<36} {med:7.2f} ms  {p95:7.2f} ms')
    print(
        f'  (near set: {pushed} pseudo-observation(s) over both modes, chosen mode '
        f'{result.chosen}, '
        f'min clearance {clearance(mean, PHASES, five, model.duration).min():+.4f} m)')


if __name__ == '__main__':
    main()
