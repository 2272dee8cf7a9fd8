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
The one timestamp rule (core.demos.merge_repeated_stamps).

Checked in Demo, RawDemo, the bag reader and the pipeline.
"""

from dataclasses import replace

from msg_adapters.arrays import stamp_to_ns
from msg_adapters.bags import demo_bag_messages, pose_stamped, read_demo_bag, read_raw_bag
from msg_adapters.bags import write_bag
import numpy as np
import pytest
from tp_promp_ros.core.demos import Demo, merge_repeated_stamps, STAMP_TOLERANCE
from tp_promp_ros.core.errors import DemoError
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.preprocess import RawDemo
from tp_promp_ros.datasets.realistic import realistic_recordings, REALISTIC_TASKS

TOPICS = {'object_a': '/object_a/pose', 'object_b': '/object_b/pose'}


def _line(times):
    times = np.asarray(times, dtype=float)
    return np.column_stack([np.arange(len(times)), 2.0 * np.arange(len(times)),
                            np.zeros(len(times))])


def test_a_run_of_equal_stamps_becomes_one_sample_holding_the_mean():
    t = [0.0, 0.1, 0.1, 0.1, 0.2, 0.3, 0.3, 0.4]
    d = Demo(t, _line(t), name='r')
    np.testing.assert_array_equal(d.times, [0.0, 0.1, 0.2, 0.3, 0.4])
    # means of samples 1-3 and 5-6
    np.testing.assert_allclose(d.states[:, 0], [0.0, 2.0, 4.0, 5.5, 7.0])
    np.testing.assert_allclose(d.states[:, 1], 2.0 * d.states[:, 0])
    assert d.merged == 3
    # the order of the samples within a run does not matter
    order = [0, 3, 1, 2, 4, 6, 5, 7]
    np.testing.assert_allclose(Demo(t, _line(t)[order]).states, d.states)
    # distinct stamps: nothing merged, the arrays as given
    plain = Demo(np.arange(6) * 0.1, _line(range(6)))
    assert plain.merged == 0 and len(plain.times) == 6


def test_backward_steps_within_the_tolerance_join_the_run_further_back_is_an_error():
    t = [0.0, 0.1, 0.1 - 0.4 * STAMP_TOLERANCE, 0.1 - 0.9 * STAMP_TOLERANCE, 0.2, 0.3, 0.4]
    d = Demo(t, _line(t))
    # the run keeps its first stamp
    np.testing.assert_array_equal(d.times, [0.0, 0.1, 0.2, 0.3, 0.4])
    assert d.merged == 2 and d.states[1, 0] == pytest.approx(2.0)
    with pytest.raises(DemoError, match=r'decreasing at index 2 '
                                        r'\(0.1 -> 0.098 s, 0.002 s back; up to 0.001 s') as e:
        Demo([0.0, 0.1, 0.098, 0.2, 0.3, 0.4], _line(range(6)), name='bag_3')
    assert 'np.float64' not in str(e.value)
    assert e.value.demo == 'bag_3' and e.value.field == 'times'
    # forward steps are samples, however small (a 1 kHz recorder)
    fast = np.arange(10) * 1e-3
    assert len(Demo(fast, _line(fast)).times) == 10
    with pytest.raises(DemoError, match='not finite at index 2'):
        Demo([0.0, 0.1, np.nan, 0.3, 0.4], _line(range(5)))


def test_quaternions_are_sign_aligned_averaged_and_normalised():
    half = np.sqrt(0.5)
    q_a = np.array([0.0, 0.0, np.sin(0.05), np.cos(0.05)])            # 0.1 rad about z
    q_b = -np.array([0.0, 0.0, np.sin(0.15), np.cos(0.15)])  # 0.3 rad about z, opposite sign
    q = np.array([[0, 0, 0, 1.0], q_a, q_b, [0, 0, half, half], [0, 0, half, half],
                  [0, 0, 1.0, 0]])
    t = [0.0, 0.1, 0.1, 0.2, 0.3, 0.4]
    d = Demo(t, np.column_stack([_line(t), q]))
    np.testing.assert_allclose(np.linalg.norm(d.states[:, 3:], axis=1), 1.0)
    mean = d.states[1, 3:]
    # half-way, not cancelled
    assert 2 * np.arctan2(mean[2], mean[3]) == pytest.approx(0.2, abs=1e-3)
    assert merge_repeated_stamps(t, np.column_stack([_line(t), q]))[2] == 1


def test_too_few_samples_after_merging_says_so_and_replace_keeps_the_count():
    with pytest.raises(DemoError, match='4 samples after merging 3 repeated stamp'):
        Demo([0, 0, 0, 0, 1, 2, 3], _line(range(7)))
    d = Demo([0, 0, 1, 2, 3, 4], _line(range(6)), {'a': RigidTransform()})
    moved = replace(d, frames={'b': RigidTransform()})
    assert moved.merged == d.merged == 1 and len(moved.times) == 5


def test_raw_demo_merges_and_counts():
    t = [0.0, 0.0, 0.1, 0.2, 0.2, 0.2, 0.3, 0.4]
    raw = RawDemo(t, _line(t), {'a': RigidTransform()}, 'rec')
    assert raw.merged == 3 and len(raw.times) == 5
    assert raw.trajectory.merged == 3


@pytest.mark.parametrize('task', REALISTIC_TASKS)
def test_repeated_stamps_lose_no_demo_in_the_core(task):
    """
    Every realistic recording becomes a demo.

    Each run of equal stamps is one sample at that stamp.
    """
    recs = realistic_recordings(task, 8, seed=11)
    for rec in recs:
        d = rec.demo()
        np.testing.assert_array_equal(d.times, np.unique(rec.times))
        assert d.merged == rec.repeated > 0
        k = int(np.argmax(np.diff(rec.times) == 0))                  # first repeated stamp
        run = rec.times == rec.times[k]
        np.testing.assert_allclose(d.states[d.times == rec.times[k], :3][0],
                                   rec.states[run, :3].mean(axis=0))


def test_bag_reader_merges_repeated_stamps(tmp_path):
    """
    A bag with repeated gripper stamps reads as the core demo of the same arrays.

    The count of merged samples is kept.
    """
    rec = realistic_recordings('pick_place', 1, seed=5)[0]
    write_bag(tmp_path / 'bag', demo_bag_messages(rec, object_topics=TOPICS))
    raw = read_raw_bag(tmp_path / 'bag', '/gripper/pose', TOPICS)
    core = rec.demo()
    assert raw.merged == core.merged == rec.repeated
    np.testing.assert_allclose(raw.times, core.times, atol=1e-9)
    np.testing.assert_allclose(raw.states, core.states, atol=1e-9)
    assert read_demo_bag(tmp_path / 'bag', '/gripper/pose', TOPICS).merged == rec.repeated


def test_with_the_tracker_rate_the_bag_reader_puts_each_sample_at_its_own_instant(tmp_path):
    """
    sample_rate: message i at i / rate s, nothing merged, the states as recorded.

    For the export's re-stamped recordings these are the true sample times; the stamps still
    set the motion start (the object poses) and the order.
    """
    rate = 12.0
    rec = realistic_recordings('pick_place', 1, seed=5, rate_hz=rate)[0]
    write_bag(tmp_path / 'bag', demo_bag_messages(rec, object_topics=TOPICS))
    stamped = read_raw_bag(tmp_path / 'bag', '/gripper/pose', TOPICS)
    timed = read_raw_bag(tmp_path / 'bag', '/gripper/pose', TOPICS, sample_rate=rate)
    assert rec.repeated > 0 and timed.merged == 0
    np.testing.assert_allclose(timed.times, rec.truth.times, atol=1e-12)
    np.testing.assert_allclose(timed.states, rec.states, atol=1e-9)
    for frame in TOPICS:
        assert np.allclose(timed.objects[frame].matrix(), stamped.objects[frame].matrix())
    demo = read_demo_bag(tmp_path / 'bag', '/gripper/pose', TOPICS, sample_rate=rate)
    assert len(demo.times) == len(rec.times) and demo.frames.keys() == TOPICS.keys()
    # a stamp truly back in time is still refused: the order of the samples is unknown
    messages = demo_bag_messages(rec, object_topics=TOPICS)
    gripper = [i for i, m in enumerate(messages) if m[0] == '/gripper/pose']
    topic, msgtype, t_ns, msg = messages[gripper[10]]  # logged in place, stamped 0.5 s back
    back_ns = stamp_to_ns(messages[gripper[9]][3].header.stamp) - 500_000_000
    messages[gripper[10]] = (topic, msgtype, t_ns, pose_stamped(
        back_ns, msg.header.frame_id, rec.states[10, :3], (0.0, 0.0, 0.0, 1.0)))
    write_bag(tmp_path / 'back', messages)
    with pytest.raises(DemoError, match='decreasing at index 10'):
        read_raw_bag(tmp_path / 'back', '/gripper/pose', TOPICS, sample_rate=rate)
