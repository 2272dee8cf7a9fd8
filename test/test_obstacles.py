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
Obstacle-aware prediction (core.obstacles) and the reaching task (core.synthetic_reaching).

Numbers, not 'runs'.
"""

import numpy as np
import pytest

from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.demos import ViaPoint
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.obstacles import (avoid_mode, avoid_obstacles, AvoidanceConfig, clearance,
                                         collision_probability, InfeasibleObstacleError, Obstacle,
                                         ObstacleError)
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.synthetic import pick_and_place, pick_and_place_scene
from tp_promp_ros.datasets.synthetic_reaching import (LEFT, nominal_scene, obstacle_grid, REACHING,
                                                      reaching_with_truth, RIGHT)

CONFIG = AvoidanceConfig()
Z = CONFIG.phases


@pytest.fixture(scope='module')
def pick():
    model = TPProMP.fit(pick_and_place(8, seed=3), basis=Basis(n_rbf=8))
    scene = pick_and_place_scene(np.random.default_rng(5), 'train')
    mean, cov = model.predict(scene, Z)
    return model, scene, mean, cov


@pytest.fixture(scope='module')
def reaching_model():
    demos = reaching_with_truth(20, seed=0)
    return TPProMP.fit([d.demo for d in demos], basis=Basis(n_rbf=8), n_components=2), demos


def mode_side(model, scene, component):
    """+1 if a component's mean detours to the left (+y) at mid-motion, -1 if to the right."""
    return np.sign(model.predict_frames(scene, [0.5], component)[0][0, :, 1].mean())


def test_obstacle_far_from_every_demo_changes_nothing(pick):
    model, scene, mean, cov = pick
    far = [
        Obstacle(mean[50, :3] + [0.0, 0.0, 2.0], 0.1, name='ceiling'),
        Obstacle([3.0, -3.0, 0.0], 0.5),
    ]
    result = avoid_obstacles(model, scene, far)
    new_mean, new_cov = result.model.predict(scene, Z)
    assert np.abs(new_mean - mean).max() <= 1e-9 and np.abs(new_cov - cov).max() <= 1e-9
    assert result.chosen == 0 and all(m.feasible and not m.via_points for m in result.modes)
    assert collision_probability(mean, cov, Z, far, model.duration).max() < 1e-12


def test_obstacle_on_the_mean_path_is_cleared_by_margin_within_the_learned_variability(pick):
    model, scene, mean, cov = pick
    obstacle = Obstacle(mean[50, :3], 0.02, name='on_path')  # centred on the mean at phase 0.5
    assert clearance(mean, Z, [obstacle], model.duration).min() == pytest.approx(-0.02)
    result = avoid_obstacles(model, scene, [obstacle], CONFIG)
    mode = result.modes[0]
    new_mean, new_cov = result.model.predict(scene, Z)
    assert clearance(new_mean, Z, [obstacle], model.duration).min() >= CONFIG.margin - 1e-4
    assert (
        collision_probability(new_mean, new_cov, Z, [obstacle], model.duration).max()
        <= CONFIG.level
    )
    assert mode.probability_before[0] > 0.1 and mode.probability[0] <= CONFIG.level
    assert 0 < mode.sigma <= CONFIG.max_sigma
    # the mean moves off at phase 0.5 by the required distance, the ends only within their
    # predicted spread
    assert np.linalg.norm(new_mean[50, :3] - mean[50, :3]) >= 0.02 + CONFIG.margin
    ends = [0, -1]
    spread = np.sqrt(np.diagonal(cov[ends, :3, :3], axis1=1, axis2=2))
    assert np.all(np.abs(new_mean[ends, :3] - mean[ends, :3]) <= CONFIG.max_sigma * spread)


def moving_obstacle(mean, duration, meet_phase, at_phase, speed=0.3):
    """
    Return an obstacle crossing the mean path sideways at speed m/s.

    It is at mean(at_phase) at time meet_phase * duration.
    """
    point = mean[int(round(at_phase * (len(Z) - 1))), :3]
    tangent = np.gradient(mean[:, :3], axis=0)[int(round(at_phase * (len(Z) - 1)))]
    side = np.cross(tangent, [0.0, 0.0, 1.0])
    v = speed * side / np.linalg.norm(side)
    return Obstacle(point - v * meet_phase * duration, 0.02, velocity=v, name='moving')


def test_moving_obstacle_is_avoided_at_the_phase_it_is_met_and_not_elsewhere(pick):
    model, scene, mean, cov = pick
    met = moving_obstacle(mean, model.duration, 0.3, 0.3)
    result = avoid_obstacles(model, scene, [met])
    new_mean, _ = result.model.predict(scene, Z)
    gap = clearance(new_mean, Z, [met], model.duration)[0]
    assert clearance(mean, Z, [met], model.duration)[0, 30] < 0        # plain: hit at phase 0.3
    assert gap.min() >= CONFIG.margin - 1e-4
    pushed = [vp.phase for vp in result.modes[0].via_points]
    assert pushed and all(abs(p - 0.3) <= 0.05 for p in pushed)
    # the same crossing 0.4 later in time: the hand is long past, nothing changes
    late = moving_obstacle(mean, model.duration, 0.7, 0.3)
    assert clearance(mean, Z, [late], model.duration).min() > 0.05
    late_mean, _ = avoid_obstacles(model, scene, [late]).model.predict(scene, Z)
    assert np.abs(late_mean - mean).max() <= 1e-9
    # and a static obstacle where the moving one is at phase 0.3 would be avoided too, so time
    # mattered
    static = Obstacle(met.centres([0.3 * model.duration])[0], 0.02)
    assert clearance(mean, Z, [static], model.duration).min() < 0


def test_impossible_obstacle_is_reported_not_returned(pick):
    model, scene, mean, _ = pick
    huge = Obstacle(mean[50, :3], 0.3, name='wall')
    mode = avoid_mode(model, scene, [huge], 0, CONFIG)
    assert not mode.feasible and mode.sigma > CONFIG.max_sigma and 'wall' in mode.reason
    with pytest.raises(InfeasibleObstacleError) as err:
        avoid_obstacles(model, scene, [huge], CONFIG)
    assert isinstance(err.value, TPProMPError) and 'learned variability' in str(err.value)
    assert not err.value.result.modes[0].feasible
    # a tighter max_sigma turns a feasible push into a report too
    on_path = Obstacle(mean[50, :3], 0.02)
    needed = avoid_mode(model, scene, [on_path], 0, CONFIG).sigma
    with pytest.raises(InfeasibleObstacleError):
        avoid_obstacles(model, scene, [on_path], AvoidanceConfig(max_sigma=0.5 * needed))


def test_mode_choice_picks_the_non_colliding_mode(reaching_model):
    model, _ = reaching_model
    scene = nominal_scene()
    first = int(np.argmax(model.mixture_weights))
    side = mode_side(model, scene, first)
    peak = model.predict_frames(scene, [0.5], first)[0][0, :, :3].mean(axis=0)
    blocker = Obstacle(peak, REACHING.obstacle_radius, name='on_first_mode')
    result = avoid_obstacles(model, scene, [blocker])
    assert result.chosen != first and mode_side(model, scene, result.chosen) == -side
    by_component = {m.component: m for m in result.modes}
    assert (
        by_component[first].probability_before[0] > 0.5
        and by_component[result.chosen].sigma == 0.0
    )
    assert result.explanation.startswith(f'chose mode {result.chosen}')
    mean, cov = result.model.predict(scene, Z)  # most probable mode of the result
    assert clearance(mean, Z, [blocker], model.duration).min() >= CONFIG.margin
    assert result.model.mixture_weights[0] == result.model.mixture_weights.max()


def test_reaching_task_grid_and_modes(reaching_model):
    model, demos = reaching_model
    grid = obstacle_grid()
    assert grid.shape == (29, 3) and len(np.unique(grid[:, :2], axis=0)) == 29
    assert np.sum(np.abs(grid[:, 1]) < 0.03) == 7  # on or next to the straight path
    for d in demos:  # each demo passes its obstacle on its side
        gap = np.linalg.norm(d.truth.states - d.obstacle, axis=1).min() - REACHING.obstacle_radius
        assert gap >= REACHING.demo_clearance - 1e-3
        if abs(d.obstacle[1]) > 1e-3:
            assert d.mode == (RIGHT if d.obstacle[1] > 0 else LEFT)
    sides = sorted(mode_side(model, nominal_scene(), c) for c in range(2))
    assert sides == [-1, 1]
    labels = model.train_labels
    modes = np.array([d.mode for d in demos])
    # mixture components = the two strategies
    assert len({(a, b) for a, b in zip(labels, modes)}) == 2


def test_conditioned_model_then_obstacles(pick):
    model, scene, mean, _ = pick
    via = ViaPoint(phase=0.8, position=mean[80, :3] + [0.0, 0.0, 0.01], std=0.002)
    conditioned = model.condition(scene, [via])
    obstacle = Obstacle(mean[40, :3], 0.02)
    new_mean, _ = avoid_obstacles(conditioned, scene, [obstacle]).model.predict(scene, Z)
    assert clearance(new_mean, Z, [obstacle], model.duration).min() >= CONFIG.margin - 1e-4
    assert np.linalg.norm(new_mean[80, :3] - via.position) < 0.01


@pytest.mark.parametrize(
    'kwargs',
    [
        {'centre': [0.0, np.nan, 0.0], 'radius': 0.1},
        {'centre': [0, 0], 'radius': 0.1},
        {'centre': [0, 0, 0], 'radius': 0.0},
        {'centre': [0, 0, 0], 'radius': 0.1, 'velocity': [np.inf, 0, 0]},
        {'centre': [0, 0, 0], 'radius': 'a'},
        {'centre': 'abc', 'radius': 0.1},
    ],
)
def test_bad_obstacles_raise(kwargs):
    with pytest.raises(ObstacleError):
        Obstacle(**kwargs)


def test_bad_settings_raise():
    with pytest.raises(ObstacleError, match='level'):
        AvoidanceConfig(level=0.7)
    for count in ({'n_phases': 2.5}, {'max_iter': True}):
        with pytest.raises(ObstacleError, match=rf'{next(iter(count))}={count[next(iter(count))]}'
                                                r' \(.*an int'):
            AvoidanceConfig(**count)
