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
The embedded sample demonstrations: tp_promp_ros/data/pick_place_samples.npz.

The file holds synthetic pick-and-place demos (see :mod:`.synthetic`) made by
``bench/make_sample_data.py`` with a fixed seed: training demos with both
objects on the right half of the table (y < 0) and one held-out test demo with
an object well inside the left half (the extrapolation region), plus the test
demo's noise-free ground truth.

Format (version 1), plain arrays only, read with ``allow_pickle=False``:
``format_version`` (1,), ``description`` str, ``seed`` (1,), ``frame_names`` (F,) str,
``train_names`` (N,) str, and per demo ``<key>_times`` (T,), ``<key>_states`` (T, D)
and ``<key>_frames`` (F, 4, 4) homogeneous poses in ``frame_names`` order, for
keys ``train_0`` .. ``train_{N-1}`` and ``test``; plus ``test_truth_states`` (T, D).
"""

from importlib import resources
import io
import zipfile

import numpy as np
from tp_promp_ros.core.demos import Demo
from tp_promp_ros.core.errors import TPProMPError
from tp_promp_ros.core.frames import RigidTransform

SAMPLE_FILE = 'pick_place_samples.npz'
FORMAT_VERSION = 1


def sample_data_path():
    """Traversable of the embedded sample file inside the installed package."""
    return resources.files('tp_promp_ros').joinpath('data', SAMPLE_FILE)


def save_sample_demos(path, train, test, test_truth, seed, description=''):
    """Write demos in the sample format (compressed .npz); all demos must share one frame order."""
    names = list(test.frames)
    arrays = {
        'format_version': np.array([FORMAT_VERSION]),
        'description': np.array(description),
        'seed': np.array([seed]),
        'frame_names': np.array(names),
        'train_names': np.array([d.name for d in train]),
    }
    for key, demo in [(f'train_{i}', d) for i, d in enumerate(train)] + [('test', test)]:
        if list(demo.frames) != names:
            raise TPProMPError(f'demo {demo.name!r}: frames {list(demo.frames)}, expected {names}')
        arrays[f'{key}_times'] = demo.times
        arrays[f'{key}_states'] = demo.states
        arrays[f'{key}_frames'] = np.stack([demo.frames[n].matrix() for n in names])
    if not np.array_equal(test_truth.times, test.times):
        raise TPProMPError("test_truth must have the test demo's times")
    arrays['test_truth_states'] = test_truth.states
    np.savez_compressed(path, **arrays)


def _demo(data, key, frame_names, name, states_key=None):
    poses = data[f'{key}_frames']
    frames = {n: RigidTransform.from_matrix(T, name=n) for n, T in zip(frame_names, poses)}
    return Demo(data[f'{key}_times'], data[states_key or f'{key}_states'], frames, name=name)


def read_sample_demos(path=None):
    """
    (train, test, test_truth) from a sample-format file.

    The embedded file when ``path`` is None.
    """
    src = sample_data_path() if path is None else path
    try:
        if path is None:
            raw = src.read_bytes()
        else:
            with open(src, 'rb') as f:
                raw = f.read()
        with np.load(io.BytesIO(raw), allow_pickle=False) as data:
            version = int(data['format_version'][0])
            if version != FORMAT_VERSION:
                raise TPProMPError(
                    f'sample data {src}: format version {version}, expected {FORMAT_VERSION}')
            frame_names = [str(n) for n in data['frame_names']]
            train = [
                _demo(data, f'train_{i}', frame_names, str(n))
                for i, n in enumerate(data['train_names'])
            ]
            test = _demo(data, 'test', frame_names, 'test')
            truth = _demo(data, 'test', frame_names, 'test_truth', states_key='test_truth_states')
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as e:
        if isinstance(e, TPProMPError):
            raise
        raise TPProMPError(f'sample data {src} is missing or unreadable: {e}') from e
    return train, test, truth


def load_sample_demos(path=None):
    """(train demos, held-out test demo) of the embedded sample data."""
    train, test, _ = read_sample_demos(path)
    return train, test
