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
Regenerate the embedded sample data tp_promp_ros/data/pick_place_samples.npz.

    .venv/bin/python bench/make_sample_data.py [--out PATH]

Fixed seed (SEED below): 8 synthetic pick-and-place training demos with both
objects on the right half of the table (y < 0) and one held-out test demo
with an object well inside the left half (y > 0.10, the extrapolation region),
plus its noise-free ground truth.  Frames 'object_a' (pick) and 'object_b'
(place); generator defaults of tp_promp_ros.datasets.synthetic (30 Hz, 2.5-4 s,
1 mm sensor noise).  The output is byte-for-byte reproducible in content
(the same seed gives the same arrays).
"""

import argparse
from pathlib import Path
import sys

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tp_promp_ros.datasets.sample_data import read_sample_demos  # noqa: E402
from tp_promp_ros.datasets.sample_data import save_sample_demos  # noqa: E402
from tp_promp_ros.datasets.synthetic import extrapolation_split_with_truth  # noqa: E402

SEED = 2024
N_TRAIN = 8
N_DISTRACTORS = 0
DEFAULT_OUT = ROOT / 'tp_promp_ros' / 'data' / 'pick_place_samples.npz'


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--out', type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    train, test, truth = extrapolation_split_with_truth(SEED, N_TRAIN, N_DISTRACTORS)
    desc = (
        'tp_promp_ros synthetic pick-and-place samples: '
        f'extrapolation_split_with_truth(seed={SEED}, '
        f'n_train={N_TRAIN}, n_distractors={N_DISTRACTORS}), made by bench/make_sample_data.py')
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_sample_demos(args.out, train, test, truth, SEED, desc)
    # read back and check the round trip
    train2, test2, truth2 = read_sample_demos(args.out)
    for a, b in zip(train + [test, truth], train2 + [test2, truth2]):
        assert a.name == b.name and np.array_equal(a.states, b.states) and np.array_equal(
            a.times, b.times)
        assert all(np.allclose(a.frames[n].matrix(), b.frames[n].matrix()) for n in a.frames)
    print(f'wrote {args.out} ({args.out.stat().st_size / 1024:.1f} KB)')
    for d in train + [test]:
        a, b = d.frames['object_a'].b, d.frames['object_b'].b
        print(f'  {d.name:8s} {len(d.times):4d} samples {d.duration:5.2f} s  '
              f'A=({a[0]:.2f}, {a[1]:+.2f})  B=({b[0]:.2f}, {b[1]:+.2f})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
