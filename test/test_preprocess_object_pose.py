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

"""Object poses from tracked parts (TP-ProMP eq. 1) by Arun, Huang & Blostein's SVD fit."""

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tp_promp_ros.core.errors import DemoError, FrameError, TPProMPError
from tp_promp_ros.core.preprocess import (
    arun_fit, choose_template, layout_distance, ObjectTemplate, spread_off_line
)


def planted(seed, n_parts=6):
    """
    Plant an object pose: the template's parts moved by x -> R x + t.

    Returns (template parts (N, 3) in the world, rotation R, translation t).
    """
    rng = np.random.default_rng(seed)
    parts = np.array([0.6, -0.2, 0.05]) + rng.uniform(-0.05, 0.05, (n_parts, 3))
    return parts, Rotation.random(random_state=seed).as_matrix(), rng.uniform(-0.3, 0.3, 3)


def rotation_angle(A, B):
    return float(np.arccos(np.clip((np.trace(A.T @ B) - 1) / 2, -1.0, 1.0)))


def test_arun_recovers_a_planted_rigid_transform_exactly():
    for seed in range(10):
        parts, R, t = planted(seed)
        fit = arun_fit(parts, parts @ R.T + t)
        np.testing.assert_allclose(fit.A, R, atol=1e-9)
        np.testing.assert_allclose(fit.b, t, atol=1e-9)


def test_arun_never_returns_a_reflection():
    parts, R, t = planted(1, n_parts=4)
    flat = parts.copy()
    flat[:, 2] = 0.05                                              # coplanar parts
    fit = arun_fit(flat, flat @ R.T + t)
    np.testing.assert_allclose(fit.A, R, atol=1e-9)
    mirrored = parts * [1, 1, -1]  # only a reflection maps parts onto these
    fit = arun_fit(parts, mirrored)
    assert np.linalg.det(fit.A) == pytest.approx(1.0)
    np.testing.assert_allclose(fit.A.T @ fit.A, np.eye(3), atol=1e-12)


def test_pose_of_eq_1_template_frame_and_moved_object():
    parts, R, t = planted(2)
    template = ObjectTemplate(parts, 'rec_0')
    c = parts.mean(axis=0)
    at_template = template.pose(parts)                            # (A1, b1) = (I, centre)
    np.testing.assert_allclose(at_template.A, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(at_template.b, c, atol=1e-12)
    moved = template.pose(parts @ R.T + t)  # (A1 A2, A1 b2 + b1) = (R, R c + t)
    np.testing.assert_allclose(moved.A, R, atol=1e-9)
    np.testing.assert_allclose(moved.b, R @ c + t, atol=1e-9)


def test_pose_copes_with_occluded_parts():
    parts, R, t = planted(3, n_parts=6)
    template = ObjectTemplate(parts)
    c = parts.mean(axis=0)
    for hidden in ([0], [1, 4], [0, 2, 5]):                       # down to 3 of 6 visible
        seen = parts @ R.T + t
        seen[hidden] = np.nan
        pose = template.pose(seen, 'rec_3', 'object_a')
        np.testing.assert_allclose(pose.A, R, atol=1e-9)
        np.testing.assert_allclose(pose.b, R @ c + t, atol=1e-9)


def test_noise_degrades_the_pose_gracefully():
    # Gaussian part noise sigma: errors grow in proportion; the position is as good as the mean of
    # N parts.
    parts, R, t = planted(4, n_parts=8)
    template = ObjectTemplate(parts)
    target_b = R @ parts.mean(axis=0) + t
    rng = np.random.default_rng(4)
    position, angle = {}, {}
    for sigma in (0.0005, 0.001, 0.002):
        errs = []
        for _ in range(200):
            pose = template.pose(parts @ R.T + t + rng.normal(0.0, sigma, parts.shape))
            errs.append((np.linalg.norm(pose.b - target_b), rotation_angle(pose.A, R)))
        position[sigma], angle[sigma] = np.mean(errs, axis=0)
        assert position[sigma] < 1.2 * sigma * np.sqrt(3 / 8)  # the centroid's RMS error, 3-D
        assert angle[sigma] < sigma / spread_off_line(parts)  # radians, ~ noise / object size
    for a, b in ((0.0005, 0.001), (0.001, 0.002)):
        assert 1.5 < position[b] / position[a] < 2.5 and 1.5 < angle[b] / angle[a] < 2.5


def test_too_few_or_collinear_parts_are_named_errors():
    parts, R, t = planted(5, n_parts=5)
    template = ObjectTemplate(parts, 'rec_0')
    seen = parts @ R.T + t
    seen[[0, 1, 2]] = np.nan
    with pytest.raises(
        DemoError,
        match=r"demo 'rec_7', field \"objects\['object_a'\]\": only 2 of 5 tracked parts",
    ):
        template.pose(seen, 'rec_7', 'object_a')
    line = np.outer(np.linspace(0.0, 0.1, 5), [1.0, 0.5, 0.0]) + [0.6, 0.0, 0.0]
    line[4] += [0.0, 0.0, 0.01]                                   # only part 4 is off the line
    stick = ObjectTemplate(line, 'rec_0')
    seen = line.copy()
    seen[4] = np.nan
    with pytest.raises(
        DemoError, match=r"demo 'rec_8'.*visible parts \[0, 1, 2, 3\]: the points are collinear"
    ):
        stick.pose(seen, 'rec_8', 'stick')
    assert np.allclose(
        stick.pose(line, 'rec_8', 'stick').b, line.mean(axis=0)
    )  # with part 4: fine
    with pytest.raises(DemoError, match=r'expected \(5, 3\) tracked parts'):
        template.pose(parts[:4], 'rec_9', 'object_a')
    with pytest.raises(TPProMPError, match='arun_fit: 2 points, need at least 3'):
        arun_fit(parts[:2], parts[:2])


def layouts_around(parts, seed, sigma=0.002, n=5):
    """``n`` noisy views of the same parts (N, 3), each moved rigidly: (name, parts) pairs."""
    rng = np.random.default_rng(seed)
    views = []
    for k in range(n):
        R = Rotation.random(random_state=seed + k).as_matrix()
        seen = parts @ R.T + rng.uniform(-0.3, 0.3, 3) + rng.normal(0.0, sigma, parts.shape)
        views.append((f'rec_{k}', seen))
    return views


def test_template_is_the_medoid_of_the_full_views_in_any_order():
    parts, _, _ = planted(6)
    views = layouts_around(parts, 6)
    swapped = views[0][1][[1, 0, 2, 3, 4, 5]]  # parts 0 and 1 mislabelled in one recording
    occluded = parts.copy()
    occluded[2] = np.nan
    views = [('bad', swapped), ('hidden', occluded)] + views
    chosen = {choose_template(order, 'object_a').source
              for order in (views, views[::-1], [views[k] for k in (3, 6, 0, 5, 1, 4, 2)])}
    assert len(chosen) == 1                                     # the same in every order
    (source,) = chosen
    full = dict(views[:1] + views[2:])
    # least summed distance to the other full views after rigid alignment, never the swap
    costs = {
        name: sum(layout_distance(layout, other) for other in full.values()) for name, layout
        in full.items()
    }
    assert source == min(costs, key=costs.get) and source != 'bad'
    np.testing.assert_array_equal(choose_template(views, 'object_a').parts, full[source])


def test_template_ties_go_to_the_first_name_and_none_seen_whole_is_an_error():
    parts, R, t = planted(6)
    occluded = parts.copy()
    occluded[2] = np.nan
    # the same layout, moved: distances 0 up to rounding, so 'rec_1' goes first by name
    views = [('rec_2', parts), ('rec_0', occluded), ('rec_1', parts @ R.T + t)]
    for order in itertools.permutations(views):
        assert choose_template(order, 'object_a').source == 'rec_1'
    # a view with another part count than most full views is never the template
    fewer = [('rec_0', parts[:5]), ('rec_1', parts + 0.1), ('rec_2', parts)]
    assert choose_template(fewer, 'object_a').source == 'rec_1'
    with pytest.raises(
        FrameError, match="object 'object_a': no demo sees all of its tracked parts"
    ):
        choose_template([('rec_0', occluded)], 'object_a')


def test_layout_distance_is_the_rms_residual_after_rigid_alignment():
    parts, R, t = planted(7)
    assert layout_distance(parts, parts @ R.T + t) < 1e-12
    bumped = parts.copy()
    bumped[0] += [0.0, 0.0, 0.01]
    d = layout_distance(parts, bumped)
    assert 0.0 < d < 0.01 / np.sqrt(len(parts))                 # alignment absorbs part of it
    assert d == pytest.approx(layout_distance(bumped, parts), abs=1e-15)
    line = np.outer(np.linspace(0.0, 0.1, 4), [1.0, 0.0, 0.0])  # collinear: still defined
    assert layout_distance(line, line + 1.0) < 1e-12
