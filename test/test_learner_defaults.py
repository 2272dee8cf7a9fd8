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
The learner with default parameters on realistic bags.

Compared against exhaustive validation of fixed configurations.
"""

from msg_adapters.bags import find_bags, read_demo_bag
import numpy as np
import pytest
from tp_promp_ros.datasets.realistic import realistic_split, write_recording_bags
from tp_promp_ros.evaluation.learner_defaults import best_fixed, fixed_errors, recording_errors
from tp_promp_ros.nodes.training import train, TrainingConfig

OBJECTS = {'pick_place': ('object_a', 'object_b'), 'shooting': ('puck', 'net')}
SPLITS = 6


@pytest.mark.parametrize('task', list(OBJECTS))
def test_default_parameters_are_within_10_percent_of_the_best_fixed_configuration(task, tmp_path):
    """
    Compare the learner's defaults with the best fixed configuration, split by split.

    Per split: 6 realistic recordings as bags -> the learner's train() with
    default parameters -> error on 5 held-out test recordings against their
    noise-free truth on their own stamps (the held-out demos as the user has
    them).  Exhaustive validation: every configuration of the learner's
    candidate grid (preprocessing x frames x n_rbf) fit as fixed settings on the
    same demos and scored on the same tests; the best is the one with the
    lowest mean over the splits, chosen knowing the tests.
    """
    topics = {o: f'/{o}/pose' for o in OBJECTS[task]}
    learner, fixed = [], []
    for s in range(SPLITS):
        split = realistic_split(task, seed=2000 + s, n_train=6, n_test=5)
        bags = tmp_path / f'bags_{s}'
        write_recording_bags(split.train, bags, object_topics=topics)
        report = train(TrainingConfig(str(bags), str(tmp_path / f'model_{s}.npz'),
                                      object_topics=topics))
        assert len(report.demos) == 6 and report.model.summary['auto']['chosen']
        learner.append(recording_errors(report.model, split.test)['recorded'])
        demos = [read_demo_bag(b, '/gripper/pose', topics) for b in find_bags(bags)]
        fixed.append(fixed_errors(demos, split.test, TrainingConfig('', '').pipeline()))
    best, best_error = best_fixed(fixed, 'recorded')
    assert np.mean(learner) <= 1.1 * best_error, (
        task, best.label, np.mean(learner), best_error)
