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
What a model's weight dimension costs to load and to predict with (issue 19: the size bounds).

    .venv/bin/python bench/bench_model_bounds.py [--dims 600 1200 2400 4800]

Per weight dimension P (3-D, 2 object frames, n_rbf = P / 6 - 4): a valid
model (diagonal weight covariance) is saved with its members stored, as
save_model writes them (the loader refuses compressed members, so a file is as
large as its arrays), then loaded and used for one prediction at 101 phases in a fresh
process; the file size, load time, prediction time and the process' peak RSS
are printed.  The measuring process raises ``limits.MAX_WEIGHTS`` to P,
so sizes the loader refuses are measured too.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import zipfile

import numpy as np

CHILD = r"""
import resource, sys, time
import numpy as np
from tp_promp_ros.core import limits
from tp_promp_ros.core.frames import RigidTransform
from tp_promp_ros.core.model_file import load_model
from tp_promp_ros.core.tppromp import TPProMP
limits.MAX_WEIGHTS = max(limits.MAX_WEIGHTS, int(sys.argv[2]))
t = time.perf_counter()
m = load_model(sys.argv[1], TPProMP)
load = time.perf_counter() - t
poses = {o: RigidTransform.from_pose([0.1 * i, 0.2, 0.0], [0, 0, 0, 1])
         for i, o in enumerate(m.object_names)}
t = time.perf_counter()
m.predict(poses, np.linspace(0, 1, 101))
predict = time.perf_counter() - t
print(load, predict, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def write_model(path, P):
    """Write a valid model file with weight dimension P (3-D, frames a and b)."""
    n_rbf = P // 6 - 4
    meta = {'format': 'tp_promp_ros.model', 'version': 3, 'objects': ['a', 'b'],
            'frames': [{'name': 'a', 'origin': 'a', 'target': None},
                       {'name': 'b', 'origin': 'b', 'target': None}],
            'frame_set': 'objects', 'up': [0.0, 0.0, 1.0], 'dim': 3, 'duration_s': 2.0,
            'basis': {'type': 'rbf+poly', 'n_rbf': n_rbf, 'width': 1.0 / n_rbf,
                      'poly_order': 3},
            'training_summary': {}}
    P = 6 * (n_rbf + 4)
    arrays = {'meta': np.array(json.dumps(meta)), 'mixture_weights': np.ones(1),
              'mean_w': np.zeros((1, P)), 'cov_w': 1e-4 * np.eye(P)[None],
              'noise_var': np.full((1, 6), 1e-6)}
    with zipfile.ZipFile(path, 'w', zipfile.ZIP_STORED) as zf:
        for name, value in arrays.items():
            with zf.open(name + '.npy', 'w', force_zip64=True) as f:
                np.lib.format.write_array(f, value)
    return P


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--dims', type=int, nargs='+', default=[600, 1200, 2400, 4800])
    args = parser.parse_args(argv)
    print('    P  file MB  load s  predict s  peak RSS MB')
    with tempfile.TemporaryDirectory() as tmp:
        for P in args.dims:
            path = os.path.join(tmp, f'p{P}.npz')
            P = write_model(path, P)
            out = subprocess.run([sys.executable, '-c', CHILD, path, str(P)], check=True,
                                 capture_output=True, text=True).stdout.split()
            load, predict, rss = map(float, out)
            print(f'{P:5d}  {os.path.getsize(path) / 2**20:7.2f}  {load:6.2f}  {predict:9.3f}'
                  f'  {rss:11.0f}')


if __name__ == '__main__':
    main()
