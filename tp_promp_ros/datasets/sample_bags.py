"""The embedded sample bags: where they live and what they hold.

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
