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
Iterative outlier removal on start and end points (TP-ProMP sec. II-B).

A demo is an outlier when its start or its end point lies more than
``n_sigma`` (default 3) standard deviations from the mean of the current set;
the test is repeated on the remaining demos until a round finds no new outlier.

The standard deviation of a set of 3-D points is the root mean square
distance from their mean, sqrt(trace of the sample covariance), so a point
is an outlier when ||x - mean|| > n_sigma * sigma; in 1-D this is the usual
3-sigma rule.  By default each demo is compared with the mean and sigma of
the *other* demos of the set: including the demo itself bounds its own
score by Samuelson's inequality (no point of n is more than sqrt(n - 1)
sample standard deviations from their mean), so with 10 demos or fewer a
3-sigma test could never fire.

Points are compared in a frame: the world (``'world'``) or one of the
demos' task frames, where the start of a pick-and-place is tight in the pick
object's frame and its end in the place object's frame.  By default each of
start and end is tested in the frame where the current set is most
consistent (smallest total variance).

``max_removed`` caps how many demos may go: a round that finds more than
the cap still allows removes only the worst (highest score) and is the
last; the tests that failed in it but were not acted on are returned as
``spared``, so the cap hides nothing.

Units: positions in metres.
"""

from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from ..demos import Demo
from ..errors import TPProMPError

WORLD = 'world'
POINTS = ('start', 'end')


@dataclass(frozen=True)
class Outlier:
    """
    One failed test: ``point`` ('start' or 'end') of demo ``demo`` in round ``round`` (from 1).

    deviation: m, distance of the point from the reference mean in ``frame``.
    sigma:     m, standard deviation (RMS distance from the mean) of the reference points.
    """

    demo: str
    round: int  # noqa: A003, public name kept
    point: str
    frame: str
    deviation: float
    sigma: float

    @property
    def score(self) -> float:
        """Deviation in standard deviations."""
        return self.deviation / self.sigma if self.sigma > 0 else float('inf')

    @property
    def reason(self) -> str:
        return (
            f'{self.point} point {self.score:.1f} sigma from the mean in frame {self.frame!r} '
            f'({self.deviation * 1e3:.1f} mm, sigma {self.sigma * 1e3:.1f} mm; round {self.round})'
        )


@dataclass(frozen=True)
class OutlierResult:
    """
    kept: the remaining demos (input order); outliers.

    Every failed test of a removed demo; rounds: rounds run; spared: failed tests of demos kept
    because removing them would exceed ``max_removed``.
    """

    kept: list[Demo]
    outliers: list[Outlier]
    rounds: int
    spared: Sequence[Outlier] = ()

    @property
    def removed(self) -> list[str]:
        """Names of the removed demos, in the order they were found."""
        return list(dict.fromkeys(o.demo for o in self.outliers))


def _points(demos: Sequence[Demo], point: str, frame: str) -> np.ndarray:
    """(n, 3) start or end positions of the demos, in ``frame``."""
    row = 0 if point == 'start' else -1
    x = np.array([d.states[row, :3] for d in demos])
    if frame == WORLD:
        return x
    return np.array([d.frames[frame].to_local(p) for d, p in zip(demos, x)])


def _tightest_frame(demos: Sequence[Demo], point: str) -> str:
    shared = set.intersection(*(set(d.frames) for d in demos))
    candidates = [WORLD] + sorted(shared)
    spread = [np.var(_points(demos, point, f), axis=0).sum() for f in candidates]
    return candidates[int(np.argmin(spread))]


def _scores(x: np.ndarray, exclude_self: bool) -> tuple[np.ndarray, np.ndarray]:
    """
    Return (deviation (n,), sigma (n,)) of each point.

    Against the others' (or all points') mean and spread.
    """
    n = len(x)
    x = x - x.mean(axis=0)  # centred: the sums below then lose no precision
    if not exclude_self:
        sigma = np.sqrt((x**2).sum() / (n - 1))
        return np.linalg.norm(x, axis=1), np.full(n, sigma)
    total, total_sq = x.sum(axis=0), (x**2).sum()
    others_mean = (total - x) / (n - 1)
    # sum over the others of ||x_j - mean||^2 = sum ||x_j||^2 - (n - 1) ||mean||^2
    others_ss = (total_sq - (x**2).sum(axis=1)) - (n - 1) * (others_mean**2).sum(axis=1)
    sigma = np.sqrt(np.maximum(others_ss, 0.0) / (n - 2))
    return np.linalg.norm(x - others_mean, axis=1), sigma


def _check_arguments(
    demos: Sequence[Demo],
    n_sigma: float,
    frame: str | None,
    exclude_self: bool,
    max_removed: int | None,
) -> tuple[float, int, int]:
    """Return (n_sigma, demos a test needs, removal budget); TPProMPError on bad arguments."""
    n_sigma = float(n_sigma)
    if not (np.isfinite(n_sigma) and n_sigma > 0):
        raise TPProMPError(f'outliers: n_sigma must be a positive number, got {n_sigma}')
    need = 3 if exclude_self else 2
    if len(demos) < need:
        raise TPProMPError(
            f'outliers: need at least {need} demos to estimate a spread, got {len(demos)}'
        )
    if frame is not None and frame != WORLD:
        missing = [d.name for d in demos if frame not in d.frames]
        if missing:
            raise TPProMPError(f'outliers: frame {frame!r} is missing in demo(s) {missing}')
    budget = len(demos) if max_removed is None else int(max_removed)
    if budget < 0:
        raise TPProMPError(f'outliers: max_removed must be >= 0 or None, got {max_removed}')
    return n_sigma, need, budget


def _round(
    kept: list[Demo], rounds: int, n_sigma: float, frame: str | None, exclude_self: bool
) -> dict[int, list[Outlier]]:
    """Return the failed tests of one round, {index in kept: [Outlier, ...]}."""
    found: dict[int, list[Outlier]] = {}
    for point in POINTS:
        f = _tightest_frame(kept, point) if frame is None else frame
        deviation, sigma = _scores(_points(kept, point, f), exclude_self)
        for k in np.flatnonzero(deviation > n_sigma * sigma):
            found.setdefault(int(k), []).append(
                Outlier(kept[k].name, rounds, point, f, float(deviation[k]), float(sigma[k]))
            )
    return found


def remove_outliers(
    demos: Iterable[Demo],
    n_sigma: float = 3.0,
    frame: str | None = None,
    exclude_self: bool = True,
    max_removed: int | None = None,
) -> OutlierResult:
    """
    Remove demos whose start or end point is more than ``n_sigma`` standard deviations off.

    The test is repeated on the demos kept until a round finds no outlier.

    demos:        list of :class:`Demo` (positions in metres; 7-D states use their position part).
    frame:        'world', a task frame name every demo has, or None to pick, per point and round,
                  the frame with the smallest spread.
    exclude_self: compare each demo with the others (default) instead of with the whole set.
    max_removed:  at most this many demos removed in all (None = no cap); a round finding more
                  removes the highest-scoring ones up to the cap, reports the others as spared
                  and is the last.
    Stops when a round finds no outlier or more than the cap allows, or fewer demos
    remain than a test needs (3, or 2 with ``exclude_self=False``).  Returns an
    :class:`OutlierResult`.
    """
    demos = list(demos)
    n_sigma, need, budget = _check_arguments(demos, n_sigma, frame, exclude_self, max_removed)
    outliers: list[Outlier] = []
    spared: list[Outlier] = []
    kept, rounds = demos, 0
    while len(kept) >= need:
        rounds += 1
        found = _round(kept, rounds, n_sigma, frame, exclude_self)
        if not found:
            break
        worst_first = sorted(found, key=lambda k: -max(o.score for o in found[k]))
        gone = set(worst_first[:budget])
        outliers.extend(o for k in sorted(gone) for o in found[k])
        spared.extend(o for k in worst_first[budget:] for o in found[k])
        budget -= len(gone)
        kept = [d for k, d in enumerate(kept) if k not in gone]
        if len(gone) < len(found):  # the cap is reached: the rest are reported, not removed
            break
    return OutlierResult(kept, outliers, rounds, spared)
