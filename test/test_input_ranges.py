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
The core's accepted input range.

Finite inputs whose scale would overflow the arithmetic raise a TPProMPError
naming the field, never a NaN result, an OverflowError or a scipy ValueError;
inputs at the edge of the range still give exact predictions.
"""

import numpy as np
import pytest
from tp_promp_ros.core import Basis, Demo, RigidTransform, TPProMP, TPProMPError, ViaPoint
from tp_promp_ros.core.demos import MAX_COORDINATE_M
from tp_promp_ros.core.errors import DemoError, RangeError
from tp_promp_ros.core.obstacles import Obstacle, ObstacleError
from tp_promp_ros.datasets.synthetic import pick_and_place, pick_and_place_scene

Z = np.linspace(0.0, 1.0, 30)


@pytest.fixture(scope='module')
def model():
    return TPProMP.fit(pick_and_place(6, seed=3), basis=Basis(n_rbf=8))


@pytest.fixture(scope='module')
def scene():
    return pick_and_place_scene(np.random.default_rng(1), 'any')


def moved(scene, offset):
    return {k: RigidTransform(v.A, v.b + offset) for k, v in scene.items()}


@pytest.mark.parametrize('x', [1e305, 1e306, -1e200, 2 * MAX_COORDINATE_M])
def test_an_object_far_out_is_rejected_not_predicted_as_nan(model, scene, x):
    far = {**scene, 'object_a': RigidTransform(scene['object_a'].A, [x, 0.0, 0.0])}
    with pytest.raises(RangeError, match=r"object poses\['object_a'\] position: .* m lies outside "
                                         r'the accepted range \[-1e\+06, 1e\+06\] m'):
        model.predict(far, Z)
    with pytest.raises(RangeError):
        model.condition(far, [ViaPoint(0.5, [0.0, 0.0, 0.0], std=0.01)])


def test_predictions_at_the_edge_of_the_range_are_exact(model, scene):
    """
    TP-ProMP is equivariant under a translation of the whole scene.

    At 1e6 m it still is, to 1e-8 m.
    """
    # the scene spans a few metres
    offset = np.array([1.0, -1.0, 0.5]) * (MAX_COORDINATE_M - 10.0)
    near_mean, near_cov = model.predict(scene, Z)
    far_mean, far_cov = model.predict(moved(scene, offset), Z)
    np.testing.assert_allclose(far_mean - offset, near_mean, atol=1e-8, rtol=0)
    np.testing.assert_allclose(far_cov, near_cov, atol=1e-15, rtol=1e-9)
    via = near_mean[15] + [0.0, 0.02, 0.0]
    near_c = model.condition(scene, [ViaPoint(0.5, via, std=0.005)]).predict(scene, Z)[0]
    far_c = model.condition(moved(scene, offset),
                            [ViaPoint(0.5, via + offset, std=0.005)]).predict(
        moved(scene, offset), Z)[0]
    np.testing.assert_allclose(far_c - offset, near_c, atol=1e-8, rtol=0)


@pytest.mark.parametrize('kwargs, pattern', [
    (dict(std=1e200),
     r'via-point std: 1e\+200 m lies outside the accepted range \[1e-09, 1e\+06\] m'),
    (dict(std=1e-200), r'via-point std: 1e-200 m lies outside'),
    (dict(cov=1e300 * np.eye(3)), r'via-point cov: 1e\+300 m\^2 lies outside'),
    (dict(position=[1e300, 0, 0], std=0.01), r'via-point position: 1e\+300 m lies outside'),
])
def test_via_points_out_of_range_raise_a_tppromp_error_not_overflow(model, scene, kwargs, pattern):
    kwargs = {'position': [0.5, 0.0, 0.1], **kwargs}
    with pytest.raises(RangeError, match=pattern):
        model.condition(scene, [ViaPoint(0.5, **kwargs)])


def test_demo_states_times_and_frames_out_of_range_name_the_demo(scene):
    d = pick_and_place(1, seed=4)[0]
    cases = [(dict(states=d.states * 1e200), 'states'), (dict(times=d.times + 1e11), 'times'),
             (dict(times=d.times * 1e6), 'duration'),
             (dict(frames={**d.frames, 'object_b': RigidTransform(b=[0, 0, 1e250])}), 'frames')]
    for change, field in cases:
        args = {**dict(times=d.times, states=d.states, frames=d.frames, name='far'), **change}
        pattern = rf"demo 'far', field .{field}.*: .* lies outside the accepted range"
        with pytest.raises(DemoError, match=pattern):
            Demo(**args)


def test_fit_on_huge_states_is_a_demo_error_not_a_scipy_error():
    demos = pick_and_place(3, seed=1)
    with pytest.raises(TPProMPError, match="field 'states'"):
        TPProMP.fit([Demo(d.times, d.states * 1e200, d.frames, d.name) for d in demos])


@pytest.mark.parametrize('kwargs, pattern', [
    (dict(centre=[1e300, 0, 0], radius=0.1), r"obstacle 'o' centre: 1e\+300 m lies outside"),
    (dict(centre=[0, 0, 0], radius=1e300), r"obstacle 'o' radius: 1e\+300 m lies outside"),
    (dict(centre=[0, 0, 0], radius=0.1, velocity=[0, 1e300, 0]),
     r"obstacle 'o' velocity: 1e\+300 m/s lies outside"),
])
def test_obstacles_out_of_range_are_rejected(kwargs, pattern):
    with pytest.raises(ObstacleError, match=pattern):
        Obstacle(name='o', **kwargs)
