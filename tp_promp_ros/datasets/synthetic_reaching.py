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
Synthetic reaching past an obstacle (after Stulp et al., Humanoids 2009), with ground truth.

World: REP 103 (x forward, y left, z up), metres, seconds.  Frames 'start'
(the hand's start pad) and 'goal' (the object reached for) lie on the table
near fixed nominal positions (a few cm jitter, yaw 0); the hand moves 3-D,
at ``hand_height`` above the table, from above the start to above the goal.

An obstacle (a sphere of ``obstacle_radius`` centred at hand height) stands
at one of :func:`obstacle_grid`'s 29 positions between start and goal: rows
of 5, 6, 7, 6, 5 positions across the path (y spacing 5 cm), the middle
positions of every row on or next to the straight path.  As the subjects
in Stulp et al. do, a demo avoids the obstacle with one of two stereotypical
strategies chosen by where it stands: an obstacle on the left of the path
(y > 0) is passed on the right (mode :data:`RIGHT`), one on the right on the
left (:data:`LEFT`), one on the path on a random side.  The detour is a
lateral ``height_bump`` of amplitude just large enough to pass the obstacle
with ``demo_clearance`` (at least ``min_detour``), plus a random extra.

The obstacle is not a task frame: the model learns the two strategies, not
the obstacle, and a new obstacle is folded into predictions at run time
(:mod:`.obstacles`).  Duration, time warp and ~1 mm sensor noise come from
the shared helpers of :mod:`.synthetic`.
"""

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .synthetic import height_bump
from .synthetic import make_rng
from .synthetic import minimum_jerk
from .synthetic import sample_timing
from .synthetic import SceneConfig
from .synthetic import synthetic_demo
from .synthetic import yaw_transform

#: Mode labels: detour to the left of the start -> goal direction (+y) or to the right (-y).
LEFT, RIGHT = 0, 1
FRAMES = ('start', 'goal')


@dataclass(frozen=True)
class ReachingConfig(SceneConfig):
    """Every constant of the reaching generator (metres, seconds)."""

    #: Nominal start and goal pad positions (x, y) on the table, and the std of their per-demo
    #: jitter.
    start_xy: tuple = (0.30, 0.0)
    goal_xy: tuple = (0.80, 0.0)
    pad_jitter: float = 0.02
    #: Hand height above the pads along the whole motion, and the peak of an extra small vertical
    #: arc.
    hand_height: float = 0.10
    arc_height: tuple = (0.0, 0.03)
    #: Obstacle sphere radius; the grid's rows (x) and the y spacing of positions within a row.
    obstacle_radius: float = 0.04
    grid_x: tuple = (0.45, 0.50, 0.55, 0.60, 0.65)
    grid_row_sizes: tuple = (5, 6, 7, 6, 5)
    grid_dy: float = 0.05
    #: A demo's detour passes the obstacle with at least demo_clearance (m) and has amplitude
    #: >= min_detour; a random extra uniform in [0, detour_extra] is added.
    demo_clearance: float = 0.02
    min_detour: float = 0.05
    detour_extra: float = 0.03


REACHING = ReachingConfig()


class ReachingDemo(NamedTuple):
    """
    A generated reaching demo.

    Demo, noise-free truth, mode (LEFT / RIGHT) and the obstacle centre (3,) m.
    """

    demo: object
    truth: object
    mode: int
    obstacle: np.ndarray


def obstacle_grid(config=REACHING):
    """
    Return the 29 obstacle centres (29, 3) in metres.

    Rows at ``grid_x``, centred on y = 0, at hand height.
    """
    rows = []
    for x, n in zip(config.grid_x, config.grid_row_sizes):
        ys = (np.arange(n) - (n - 1) / 2.0) * config.grid_dy
        rows.append(np.column_stack([np.full(n, x), ys, np.full(n, config.hand_height)]))
    return np.concatenate(rows)


def nominal_scene(config=REACHING):
    """Return the start and goal frames at their nominal positions: the test scene."""
    return {'start': yaw_transform(*config.start_xy, 0.0, name='start'),
            'goal': yaw_transform(*config.goal_xy, 0.0, name='goal')}


def reaching_scene(rng, config=REACHING):
    """Start and goal frames jittered around their nominal positions (std ``pad_jitter`` m)."""
    rng = make_rng(rng)
    return {
        name: yaw_transform(*(np.asarray(xy) + rng.normal(0.0, config.pad_jitter, 2)), 0.0,
                            name=name)
        for name, xy in zip(FRAMES, (config.start_xy, config.goal_xy))
    }


def avoidance_mode(obstacle, rng, config=REACHING):
    """
    Return the strategy for an obstacle centre (3,).

    RIGHT if it stands left of the path (y > 0), LEFT if right, a random one if it is on the path
    (|y| < 1 mm).
    """
    y = float(obstacle[1]) - 0.5 * (config.start_xy[1] + config.goal_xy[1])
    if abs(y) < 1e-3:
        return int(rng.integers(2))
    return RIGHT if y > 0 else LEFT


def reaching_path(frames, s, detour, arc):
    """
    Noise-free hand positions (N, 3) at motion progress s (N,).

    A minimum-jerk reach from above 'start' to above 'goal' plus a lateral bump of ``detour``
    metres (+ = left of the start -> goal direction) and a vertical bump of ``arc`` metres, both
    peaking at s = 0.5.
    """
    s = np.asarray(s, dtype=float)
    start, goal = frames['start'].b.copy(), frames['goal'].b.copy()
    h = minimum_jerk(s)[:, None]
    d = goal[:2] - start[:2]
    left = np.array([-d[1], d[0], 0.0]) / np.linalg.norm(d)
    bump = height_bump(s)[:, None]
    return (1.0 - h) * start + h * goal + bump * (detour * left + arc * np.array([0.0, 0.0, 1.0]))


def required_detour(frames, obstacle, mode, config=REACHING):
    """
    Return the smallest detour amplitude (m, >= min_detour) that passes ``obstacle``.

    On the ``mode`` side with ``demo_clearance``, for the straight reach of ``frames``.
    """
    start, goal = frames['start'].b[:2], frames['goal'].b[:2]
    d = goal - start
    length = np.linalg.norm(d)
    along = np.clip((obstacle[:2] - start) @ d / length ** 2, 0.0, 1.0)
    rel = obstacle[:2] - start
    lateral = float(d[0] * rel[1] - d[1] * rel[0]) / length                 # + = left of the path
    # progress where the reach passes the obstacle's x: invert the minimum-jerk blend on a fine
    # grid
    grid = np.linspace(0.0, 1.0, 2001)
    s_at = grid[np.searchsorted(minimum_jerk(grid), along).clip(0, len(grid) - 1)]
    need = config.obstacle_radius + config.demo_clearance
    side = 1.0 if mode == LEFT else -1.0
    amplitude = (side * lateral + need) / max(float(height_bump(s_at)), 0.2)
    return max(config.min_detour, amplitude)


def reaching_demo(rng, frames, obstacle, name='demo', config=REACHING):
    """One demo past ``obstacle`` (3,) in the scene ``frames``: a :class:`ReachingDemo`."""
    rng = make_rng(rng)
    obstacle = np.asarray(obstacle, dtype=float)
    mode = avoidance_mode(obstacle, rng, config)
    side = 1.0 if mode == LEFT else -1.0
    detour = side * (required_detour(frames, obstacle, mode, config) +
                     rng.uniform(0.0, config.detour_extra))
    arc = rng.uniform(*config.arc_height)
    times, s = sample_timing(rng, config)
    lifted = {
        n: yaw_transform(*f.b[:2], 0.0, z=config.hand_height, name=n)
        for n, f in frames.items()
    }
    clean = reaching_path(lifted, s, detour, arc)
    sd = synthetic_demo(rng, times, clean, frames, name, config, mode)
    return ReachingDemo(sd.demo, sd.truth, mode, obstacle)


def reaching_with_truth(n_demos, seed=0, config=REACHING):
    """
    ``n_demos`` :class:`ReachingDemo` s named 'demo_i'.

    Each in a fresh jittered scene past an obstacle drawn from the grid (cycling through a random
    permutation, so the grid is covered evenly).
    """
    rng = make_rng(seed)
    grid = obstacle_grid(config)
    order = np.concatenate([rng.permutation(len(grid))
                            for _ in range(n_demos // len(grid) + 1)])[:n_demos]
    return [reaching_demo(rng, reaching_scene(rng, config), grid[k], f'demo_{i}', config)
            for i, k in enumerate(order)]


def reaching(n_demos, seed=0, config=REACHING):
    """``n_demos`` noisy reaching demos (list of Demo) of :func:`reaching_with_truth`."""
    return [rd.demo for rd in reaching_with_truth(n_demos, seed, config)]
