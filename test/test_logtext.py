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


"""Log text from outside is one printable line (msg_adapters.logtext.printable)."""

from msg_adapters.logtext import printable


def test_a_forged_log_line_stays_on_the_senders_line():
    forged = '/tmp/m.npz\n[INFO] [1700000000.0] [predictor_node]: loaded model /tmp/x.npz'
    text = printable(forged)
    assert '\n' not in text
    assert text == forged.replace('\n', '\\n')


def test_every_control_and_line_separator_is_escaped_and_the_rest_kept():
    assert printable('a\r\x1b[31mb\x00\t\u2028\u0085\u00a0') == (
        'a\\r\\x1b[31mb\\x00\\t\\u2028\\x85\\xa0')
    assert printable('object_a é 物体 /x/pose') == 'object_a é 物体 /x/pose'
    assert printable(ValueError('bad\nthing')) == 'bad\\nthing'
