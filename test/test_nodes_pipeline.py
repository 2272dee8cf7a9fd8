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
The README's ROS pipeline (tp_promp_ros.examples.pipeline_demo) end to end.

As a user runs it.
"""

import re
import subprocess
import sys

import numpy as np
from tp_promp_ros.examples.pipeline_demo import FIGURE, GOAL_SHIFT
from tp_promp_ros.testing.launch import child_env


def test_pipeline_demo_trains_serves_replays_conditions_and_plots(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            '-m',
            'tp_promp_ros.examples.pipeline_demo',
            '--out',
            str(tmp_path),
            '--n-rbf',
            '8',
            '--rate',
            '2',
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=child_env(),
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'learner: 7 demo bags' in out.stdout and '(demo_7 held out)' in out.stdout
    assert 'predictor: 5 paths for 5 replayed scenes' in out.stdout
    # the held-out demo followed: near 30 % nearer its recorded rest than the scene alone (at
    # rate 2, n_rbf 8: 44.0 - 44.5 against 53.3 - 54.7 mm, 6 runs, 3 of them beside three busy
    # processes), near 60 % about as near (16.4 - 17.9 against 18.0 - 20.3 mm, the update then
    # depending on the timing); the phase within 0.04 (0.022 - 0.024 and 0.000 - 0.003; timed
    # from the follower's start instead of the model's onset, 0.042 - 0.065 before 60 %).
    # Rate 2, not 4: at 4 (the motion in about half a second) a loaded CI host starved the
    # predictor through the replayed scene's first poses: it followed with no scene-only path of
    # that scene before (one CI run), or scored against a path of half the old scene (231 mm)
    follow = re.findall(r'at (\d+) % the rest ([\d.]+) mm off \(the scene alone ([\d.]+) mm\), '
                        r'the phase ([\d.]+) off', out.stdout)
    assert len(follow) == 2, out.stdout
    for (at, rest, alone, phase), want, most in zip(follow, (30, 60), (0.9, 1.1)):
        assert abs(int(at) - want) <= 10 and float(rest) < most * float(alone), out.stdout
        assert float(phase) < 0.04, out.stdout
    end_mm = float(re.search(r'plan ends ([\d.]+) mm from it', out.stdout).group(1))
    # the plan goes most of the way to the goal (std 3 mm, a compromise with the model's own spread
    # there)
    assert end_mm < 0.15 * 1e3 * float(np.linalg.norm(GOAL_SHIFT))
    png = (tmp_path / FIGURE).read_bytes()
    assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 20_000
    assert (tmp_path / 'model.npz').is_file()
