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
The embedded sample bags: where they live and what they hold.

Made by ``bench/make_sample_bags.py`` from the embedded sample demos (see
:mod:`tp_promp_ros.datasets.sample_data`):

- ``data/sample_bags/demos/demo_<i>``: one recorded demonstration each (mcap):
  the gripper on GRIPPER_TOPIC, both objects on OBJECT_TOPICS, all in FRAME_ID;
- ``data/sample_bags/object_poses``: a recorded object-pose stream (mcap) of
  a few scenes, one object moving at a time, for replay into the predictor.
"""

from pathlib import Path

SAMPLE_BAGS = Path(__file__).resolve().parents[1] / 'data' / 'sample_bags'
DEMO_BAGS = SAMPLE_BAGS / 'demos'
OBJECT_BAG = SAMPLE_BAGS / 'object_poses'

FRAME_ID = 'world'
GRIPPER_TOPIC = '/gripper/pose'
OBJECT_TOPICS = {'object_a': '/object_a/pose', 'object_b': '/object_b/pose'}
