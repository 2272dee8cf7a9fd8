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
The predictor's rate limit on a node clock that may jump back; ROS-free.

With ``use_sim_time`` the node clock is whatever ``/clock`` says: a replay
restarting, ``bag_replay --loop`` or a simulator reset sets it back.  An
interval measured from a time that now lies in the future would never end,
so :class:`ClockWatch` notices the jump and :class:`RateLimit` never waits
longer than one interval, whatever the clock did.
"""

from typing import Optional


class ClockWatch:
    """Remember the last node-clock reading and tell when the clock went back."""

    def __init__(self):
        self.last_ns: Optional[int] = None

    def back(self, now_ns: int) -> int:
        """Return how far (ns) the clock went back since the last reading (0: it did not)."""
        jump = 0 if self.last_ns is None else max(0, self.last_ns - now_ns)
        self.last_ns = now_ns
        return jump


class RateLimit:
    """
    At most ``max_rate`` events per second of the node clock.

    Intervals are spaced from the start of the last event, so the time an
    event takes is not added to them.
    """

    def __init__(self):
        self.last_ns: Optional[int] = None

    def wait(self, now_ns: int, max_rate: float) -> float:
        """
        Return the seconds until the next event may happen (0: now).

        Never more than 1 / ``max_rate``: a clock set back before the last
        event (a replay restarting) lets the next one through at once.
        """
        if self.last_ns is None or now_ns < self.last_ns:
            return 0.0
        return max(0.0, (self.last_ns - now_ns) / 1e9 + 1.0 / max_rate)

    def mark(self, now_ns: int) -> None:
        """Record an event starting at ``now_ns``."""
        self.last_ns = now_ns
