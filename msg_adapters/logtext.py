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
Log text from outside (paths, topic names, frame ids, library errors) made safe to print; ROS-free.

A string published by anyone on the domain, or read from a bag, may hold a
newline followed by a genuine-looking ``[INFO] ...`` line, or terminal escape
sequences.  :func:`printable` escapes every control character, so one log
call is always one line of the sender's text.
"""


def printable(text: object) -> str:
    r"""
    Return ``str(text)`` with every control or line-separator character escaped.

    ``\n`` becomes the two characters ``\`` ``n``, ESC becomes ``\x1b``,
    U+2028 ``\u2028``; everything else (printable Unicode included) is kept.
    """
    text = str(text)
    if text.isprintable():
        return text
    # str.isprintable is false for every control (Cc, Cf, ...) and separator (Z*) but ' '.
    return ''.join(ch if ch.isprintable() else ch.encode('unicode_escape').decode('ascii')
                   for ch in text)
