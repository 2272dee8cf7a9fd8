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

from dataclasses import replace

from msg_adapters.bags import find_bags, read_demo_bag
from tp_promp_ros.datasets.realistic import realistic_split, write_recording_bags
from tp_promp_ros.evaluation.learner_defaults import best_fixed, fixed_errors, recording_errors
from tp_promp_ros.nodes.training import train, TrainingConfig

TOPICS = {'puck': '/puck/pose', 'net': '/net/pose'}


def test_default_parameters_find_the_stroke_frame_and_come_near_the_best_fixed_configuration(
        tmp_path):
    """
    On one realistic shooting split the learner's defaults beat its fixed settings.

    6 realistic recordings as bags -> the learner's train() with default
    parameters (auto) and with auto off -> error on 5 held-out test recordings
    against their noise-free truth on their own stamps.  Shooting's stroke
    lives in the puck -> net frame, which the fixed settings (own object
    frames) lack and auto finds.  Exhaustive validation: every configuration
    of the learner's candidate grid fit as fixed settings and scored on the
    same tests (an oracle that knows the tests).  The claim over 20 splits and
    all four tasks is bench/bench_learner_defaults.py's.
    """
    split = realistic_split('shooting', seed=2000, n_train=6, n_test=5)
    bags = tmp_path / 'bags'
    write_recording_bags(split.train, bags, object_topics=TOPICS)
    config = TrainingConfig(str(bags), str(tmp_path / 'model.npz'), object_topics=TOPICS)
    defaults = train(config).model
    fixed = train(replace(config, auto=False)).model
    assert len(defaults.summary['demos']) == 6 and defaults.summary['auto']['chosen']
    error = recording_errors(defaults, split.test)['recorded']
    demos = [read_demo_bag(b, '/gripper/pose', TOPICS) for b in find_bags(bags)]
    best, best_error = best_fixed(
        [fixed_errors(demos, split.test, TrainingConfig('', '').pipeline())], 'recorded')
    assert error <= 1.1 * best_error, (best.label, error, best_error)
    assert error <= 0.75 * recording_errors(fixed, split.test)['recorded']
