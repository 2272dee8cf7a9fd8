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
What the predictor's work budget counts, measured on the core (nodes/parameters.py).

    .venv/bin/python bench/bench_prediction_budget.py [--repeats R]

Models fit (``auto`` off, EM) on synthetic demos: pick-and-place (3-D, 2
objects) and pouring (7-D, 2 objects), frames 'objects' or 'all', n_rbf 21 or
100, 1 or 2 mixture components.  Per model and n_points (the node's phases,
``linspace(0, 1, n_points)``) it times, min of R runs, single BLAS thread:

- ``build``: ``model.at_phases(phases)``, the plan the node builds once per
  model and n_points;
- ``predict``: ``plan.predict_modes(scene)``, a prediction without via-points;
- ``V vias``: ``plan.condition(scene, vias).predict_modes(scene)`` with V
  position via-points (the node's max_via_points 20 + the 2 of ~/condition).

Each row also prints the estimate of :mod:`tp_promp_ros.nodes.parameters`
(:func:`plan_seconds`, :func:`prediction_seconds`, which add the node's own
per-pose cost), so an estimate below its measurement shows at once.
"""

import argparse
import timeit

# before numpy loads: OpenBLAS reads its thread count once, when numpy imports it
from tp_promp_ros import single_blas_thread  # noqa: F401,I100
import numpy as np  # noqa: I100
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.demos import ViaPoint
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.synthetic import pick_and_place
from tp_promp_ros.datasets.synthetic_tasks import pouring_with_truth
from tp_promp_ros.nodes.parameters import component_weights, plan_seconds, prediction_seconds

MODELS = [  # (name, dim, frames, n_rbf, components)
    ('pick 3-D objects', 3, 'objects', 21, 1),
    ('pick 3-D all', 3, 'all', 21, 1),
    ('pick 3-D all, 2 modes', 3, 'all', 21, 2),
    ('pick 3-D all n_rbf 100', 3, 'all', 100, 1),
    ('pour 7-D objects', 7, 'objects', 21, 1),
    ('pour 7-D all', 7, 'all', 21, 1),
    ('pour 7-D all, 2 modes', 7, 'all', 21, 2),
]
N_POINTS = (23, 100, 400)
N_VIAS = (2, 22)


def fit(dim, frames, n_rbf, n_components):
    """Return a model fit on 10 synthetic demos (3-D pick-and-place, 7-D pouring)."""
    if dim == 3:
        demos = pick_and_place(10, seed=1)
    else:
        demos = [sd.demo for sd in pouring_with_truth(10, seed=1)]
    return TPProMP.fit(demos, Basis(n_rbf=n_rbf), frames=frames, n_components=n_components,
                       max_iter=30)


def best(fn, repeats):
    """Return the least wall time (s) of ``repeats`` calls of fn()."""
    return min(timeit.repeat(fn, number=1, repeat=repeats))


def scene_of(model):
    """Return a scene of the model's objects 0.3 m apart."""
    from tp_promp_ros.core.frames import RigidTransform
    return {o: RigidTransform.from_pose([0.4 + 0.1 * i, 0.3 * i - 0.1, 0.0], [0, 0, 0, 1])
            for i, o in enumerate(model.object_names)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args(argv)
    print('model                     W per mode  points  build ms (est)  predict ms (est)'
          + ''.join(f'  {v:2d} vias ms (est)' for v in N_VIAS))
    for name, dim, frames, n_rbf, n_components in MODELS:
        model = fit(dim, frames, n_rbf, n_components)
        weights = component_weights(model)
        scene = scene_of(model)
        mean = model.predict(scene, np.linspace(0, 1, 50))[0]
        for n_points in N_POINTS:
            phases = np.linspace(0.0, 1.0, n_points)
            build = best(lambda: model.at_phases(phases), args.repeats)
            plan = model.at_phases(phases)
            row = (f'{name:25s} {str(weights):>10s}  {n_points:6d}  '
                   f'{1e3 * build:6.2f} ({1e3 * plan_seconds(n_points, weights):6.2f})  '
                   f'{1e3 * best(lambda: plan.predict_modes(scene), args.repeats):6.2f} '
                   f'({1e3 * prediction_seconds(n_points, weights, 0):6.2f})  ')
            for n_via in N_VIAS:
                picks = np.linspace(0, len(mean) - 1, n_via).round().astype(int)
                vias = [ViaPoint(phase=k / (len(mean) - 1), position=mean[k, :3] + 0.01, std=0.01)
                        for k in picks]
                took = best(lambda: plan.condition(scene, vias).predict_modes(scene),
                            args.repeats)
                row += (f'    {1e3 * took:6.2f} '
                        f'({1e3 * prediction_seconds(n_points, weights, n_via):6.2f})')
            print(row, flush=True)


if __name__ == '__main__':
    main()
