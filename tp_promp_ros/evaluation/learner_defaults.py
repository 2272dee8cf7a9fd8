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
The learner's settings on realistic recordings: its defaults against every fixed configuration.

A configuration is a candidate of :mod:`tp_promp_ros.core.auto` (preprocessing
x frame set x n_rbf) used as fixed settings: fit on all training demos
(preprocessed by the learner's pipeline with cropping / DTW alignment set as
the candidate says) and scored on held-out test recordings.  Exhaustive
validation scores every configuration; the best fixed configuration of a task
is the one with the lowest mean error over its splits.

Error of a model on a test recording: the mean position distance (m) of the
predicted mean for the recording's tracked object poses to its noise-free
truth, at :data:`~tp_promp_ros.core.auto.PHASES` phases of their own
durations; over several recordings, the mean.  The truth runs on one of two
clocks (:func:`truth_of`): 'recorded', the recording's own stamps (the
export's, as the user has them: the held-out demo as recorded, noise-free),
or 'true', the instants the tracker took the samples, which the export's
stamps warp and the user never sees.  Used by
``bench/bench_learner_defaults.py`` and the tests.
"""

import numpy as np

from tp_promp_ros.core.auto import (
    candidate_grid, fit_candidate, PHASES, preprocess, preprocessing_variants)
from tp_promp_ros.core.demos import Demo, states_at
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.metrics import position_distance
from tp_promp_ros.core.tppromp import TPProMP


def path_error(positions, truth):
    """
    Mean distance (m) of positions to a truth Demo at their phases.

    positions (T, 3) are evenly spaced in phase on [0, 1].
    """
    z = np.linspace(0.0, 1.0, len(positions))
    return float(position_distance(positions[:, :3], states_at(truth, z)[:, :3]).mean())


#: Clocks of the truth (see the module docstring).
CLOCKS = ('recorded', 'true')


def truth_of(recording, clock):
    """
    Return the noise-free truth of a RealisticRecording as a Demo on ``clock``.

    ``clock``: its own stamps ('recorded', runs of equal stamps merged as in
    every Demo) or the true sample times ('true').
    """
    if clock not in CLOCKS:
        raise ValueError(f'clock must be one of {CLOCKS}, got {clock!r}')
    truth = recording.truth
    if clock == 'true':
        return truth
    return Demo(recording.times, truth.states, truth.frames, truth.name)


def recording_errors(model, recordings, phases=PHASES):
    """
    Clock -> mean of the model's error (m) over the recordings.

    recordings: :class:`~tp_promp_ros.datasets.realistic.RealisticRecording` s.
    """
    z = np.linspace(0.0, 1.0, phases)
    means = [model.predict(r.frames, z)[0] for r in recordings]
    return {clock: float(np.mean([path_error(m, truth_of(r, clock))
                                  for m, r in zip(means, recordings)]))
            for clock in CLOCKS}


def configurations(pipeline):
    """
    Label -> Pipeline (None: as given) and the candidate grid over them.

    Both as the learner's auto uses them.
    """
    pipelines = preprocessing_variants(pipeline)
    return pipelines, candidate_grid(preprocessings=tuple(pipelines))


def fixed_errors(demos, tests, pipeline, **fit_options):
    """
    Candidate -> :func:`recording_errors` of every configuration as fixed settings.

    Errors in m; inf where the configuration cannot be fit.

    demos: the training recordings as :class:`Demo` s (as the learner reads them);
    tests: held-out RealisticRecordings; pipeline: the learner's pipeline.
    """
    pipelines, grid = configurations(pipeline)
    sets, out = {}, {}
    for c in grid:
        try:
            if c.preprocessing not in sets:
                sets[c.preprocessing] = preprocess(pipelines[c.preprocessing], demos)[0]
            model = fit_candidate(TPProMP, c, sets[c.preprocessing], **fit_options)
            out[c] = recording_errors(model, tests)
        except TPProMPError:
            out[c] = dict.fromkeys(CLOCKS, np.inf)
    return out


def best_fixed(per_split, clock):
    """
    (candidate, mean error) of the lowest mean over splits on ``clock``.

    per_split: a list of :func:`fixed_errors`.
    """
    means = {c: float(np.mean([errors[c][clock] for errors in per_split])) for c in per_split[0]}
    best = min(means, key=means.get)
    return best, means[best]
