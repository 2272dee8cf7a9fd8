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
The model file as an untrusted input, and what a valid file must still do.

Every field validated on load, sizes bounded before reading, only regular
files opened, interrupted writes cleaned up.
"""

import json
import os
import re
import resource
import signal
import struct
import subprocess
import sys
import threading
import time
import zipfile

import numpy as np
import pytest
from tp_promp_ros.core import limits, model_file
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.core.errors import ModelFileError, TPProMPError
from tp_promp_ros.core.model_file import load_model, save_model
from tp_promp_ros.core.observe import Trust, TRUST_KEY
from tp_promp_ros.core.tppromp import TPProMP
from tp_promp_ros.datasets.synthetic import pick_and_place

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope='module')
def model():
    return TPProMP.fit(pick_and_place(5, seed=2), basis=Basis(n_rbf=5))


@pytest.fixture(scope='module')
def parts(model, tmp_path_factory):
    """Return the members of a valid file, to corrupt one at a time."""
    path = save_model(model, tmp_path_factory.mktemp('good') / 'good.npz')
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def write(path, parts, **changes):
    """
    Write an .npz of ``parts`` with ``changes``.

    changes: member -> array, or meta key -> value under 'meta_<key>'.
    """
    meta = json.loads(str(parts['meta']))
    arrays = {k: v for k, v in parts.items() if k != 'meta'}
    for k, v in changes.items():
        if k.startswith('meta_'):
            meta[k[5:]] = v
        elif v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
    return path


def load_fails(path, pattern):
    with pytest.raises(ModelFileError, match=pattern) as info:
        load_model(path, TPProMP)
    assert str(path) in str(info.value)


def test_a_valid_file_round_trips(tmp_path, model, parts):
    loaded = load_model(write(tmp_path / 'same.npz', parts), TPProMP)
    scene = {n: p for n, p in pick_and_place(1, seed=9)[0].frames.items()}
    z = np.linspace(0, 1, 7)
    np.testing.assert_array_equal(loaded.predict(scene, z)[0], model.predict(scene, z)[0])


def test_a_path_with_no_folder_or_name_and_a_model_class_that_cannot_take_it_are_errors(
        tmp_path, model):
    with pytest.raises(ModelFileError, match=f'its folder {tmp_path}/missing does not exist; '
                                             'nothing written'):
        save_model(model, tmp_path / 'missing' / 'm.npz')
    with pytest.raises(ModelFileError, match="'': not a file name; nothing written"):
        save_model(model, '')
    assert list(tmp_path.iterdir()) == []
    path = save_model(model, tmp_path / 'm.npz')
    with pytest.raises(ModelFileError, match='model_cls dict does not take the arguments of '
                                             'TPProMP'):
        load_model(path, dict)


def test_the_same_model_is_the_same_bytes_whenever_and_however_long_it_took(tmp_path, model):
    """The summary's timings are not written, and every member has the one date."""
    timed = [model.replaced(summary={**model.summary, 'seconds': s, 'auto': {
        'seconds': s, 'candidates': [{'n_rbf': 5, 'seconds': s}]}}) for s in (1.5, 20.25)]
    first = save_model(timed[0], tmp_path / 'first.npz')
    time.sleep(2.1)  # past a zip date's 2 s resolution
    second = save_model(timed[1], tmp_path / 'second.npz')
    assert open(first, 'rb').read() == open(second, 'rb').read()
    with zipfile.ZipFile(first) as zf:
        assert {i.date_time for i in zf.infolist()} == {model_file.MEMBER_DATE}
        assert sorted(zf.namelist()) == sorted(
            f'{m}.npy' for m in ('meta', *model_file.MEMBERS[model_file.MODEL_VERSION]))
    loaded = load_model(first, TPProMP)
    assert loaded.summary == {**model.summary, 'auto': {'candidates': [{'n_rbf': 5}]}}
    with np.load(first) as z:  # numpy reads it as its own
        np.testing.assert_array_equal(z['cov_w'][0], model.components[0].cov)


def test_non_finite_or_non_positive_noise_is_rejected(tmp_path, parts):
    for value, pattern in ((np.inf, r'noise_var: not finite at index \(0, 2\)'),
                           (np.nan, r'noise_var: not finite'),
                           (0.0, r'noise_var\[0\]\[2\]: must be a positive variance, got 0.0'),
                           (-1e-6, r'noise_var\[0\]\[2\]: must be a positive variance')):
        noise = parts['noise_var'].copy()
        noise[0, 2] = value
        load_fails(write(tmp_path / 'noise.npz', parts, noise_var=noise), pattern)


def test_a_covariance_corrupted_only_above_the_diagonal_is_rejected(tmp_path, parts, model):
    """
    Cholesky reads one triangle: the upper one must be checked too.

    It drives the prediction.
    """
    cov = parts['cov_w'].copy()
    cov[0, 3, 40] += 0.05  # row 3 < column 40: upper triangle only
    path = write(tmp_path / 'upper.npz', parts, cov_w=cov)
    load_fails(path, r'cov_w\[0\]: not symmetric \(max \|C - C\^T\| = 0.05\)')
    # Rounding-level asymmetry is not corruption.
    cov = parts['cov_w'] * (1 + 1e-15 * np.triu(np.ones_like(parts['cov_w'][0]), 1))
    load_model(write(tmp_path / 'rounding.npz', parts, cov_w=cov), TPProMP)


def test_a_symmetric_but_indefinite_covariance_is_rejected(tmp_path, parts):
    cov = parts['cov_w'].copy()
    cov[0] -= 2 * np.eye(cov.shape[1]) * np.linalg.eigvalsh(cov[0]).max()
    load_fails(write(tmp_path / 'indefinite.npz', parts, cov_w=cov),
               r'cov_w\[0\]: not positive definite')


def test_non_finite_means_and_bad_mixture_weights_are_rejected(tmp_path, parts):
    mean = parts['mean_w'].copy()
    mean[0, 7] = np.nan
    load_fails(write(tmp_path / 'mean.npz', parts, mean_w=mean),
               r'mean_w: not finite at index \(0, 7\)')
    load_fails(write(tmp_path / 'w.npz', parts, mixture_weights=np.array([np.inf])),
               'mixture_weights: not finite')
    two = dict(parts, mean_w=np.repeat(parts['mean_w'], 2, 0),
               cov_w=np.repeat(parts['cov_w'], 2, 0),
               noise_var=np.repeat(parts['noise_var'], 2, 0))
    load_fails(write(tmp_path / 'neg.npz', two, mixture_weights=np.array([1.5, -0.5])),
               r'mixture_weights: must be >= 0 and sum to 1, got \[1.5, -0.5\]')


@pytest.mark.parametrize('duration', [float('nan'), 0.0, -2.0, 1e12, float('inf'), '3 s', None,
                                      pytest.param(10 ** 400, id='int beyond floats')])
def test_a_duration_out_of_range_is_rejected(tmp_path, parts, duration):
    load_fails(write(tmp_path / 'duration.npz', parts, meta_duration_s=duration),
               r'meta.duration_s: expected a duration in \[0.001, 86400.0\] s')


@pytest.mark.parametrize('key, value, pattern', [
    ('dim', 4, r'meta.dim: expected state dimension 3 or 7'),
    ('dim', [3], r'meta.dim: expected state dimension 3 or 7'),
    ('up', [0, 0, float('nan')], r'meta.up: expected 3 finite numbers'),
    # a norm that underflows to 0 or overflows: a paired frame's FrameError at every prediction
    ('up', [0, 0, 1e-320], r'meta.up: expected 3 finite numbers of a norm > 0 and finite, got '
                           r'\[0, 0, 1e-320\]'),
    ('up', [1e308, 1e308, 0], r'meta.up: expected 3 finite numbers of a norm > 0 and finite'),
    ('up', [0, 0, 10 ** 400], r'meta.up: expected 3 finite numbers'),  # was OverflowError
    ('objects', ['object_a', 'object_a'], r'meta.objects: expected 1 to 64 distinct names'),
    ('frames', [{'origin': 'nowhere', 'target': None}],
     r'meta.frames: expected a list of frames'),
    ('basis', {'type': 'rbf+poly', 'n_rbf': 10 ** 9, 'width': 0.1, 'poly_order': 1},
     r'meta.basis: expected a basis'),
    ('basis', {'type': 'rbf+poly', 'n_rbf': 5, 'width': -1.0, 'poly_order': 1},
     r'meta.basis: .*width'),
    ('basis', {'type': 'rbf+poly', 'n_rbf': 5, 'width': 10 ** 400, 'poly_order': 1},
     r'meta.basis: OverflowError: int too large to convert to float'),
    ('version', [2], r'model format version \[2\] is not supported'),
    ('training_summary', [1, 2], r'meta.training_summary: expected an object'),
])
def test_bad_metadata_fields_are_named(tmp_path, parts, key, value, pattern):
    load_fails(write(tmp_path / 'meta.npz', parts, **{f'meta_{key}': value}), pattern)


#: An observation trust as calibrate_observation stores it (its tables left out: never read).
TRUST = {'fractions': [0.1, 0.3, 0.5], 'trust': [{'scale': 16.0, 'keep_end': True, 'samples': 1},
                                                 None, {'scale': 4.0, 'keep_end': False}],
         'duration_rate': 0.25, 'mode_evidence': 'all', 'mode_end': 'own'}


@pytest.mark.parametrize('changes, problem', [
    ('x', 'observation_trust: expected an object, got str'),  # was AttributeError in observe
    (None, 'observation_trust: expected an object, got NoneType'),
    ({'duration_rate': float('nan')}, 'observation_trust.duration_rate: expected a number in '
                                      '[0, 1], got nan'),
    ({'duration_rate': -1e300}, 'observation_trust.duration_rate: expected a number in [0, 1], '
                                'got -1e+300'),
    ({'fractions': []}, 'observation_trust.fractions: expected a non-empty list of numbers in '
                        '(0, 1), got []'),
    ({'trust': [None]}, 'observation_trust.trust: expected a list of 3 entries, one per '
                        'fraction, got [None]'),
    ({'trust': [None, {'keep_end': True}, None]},
     'observation_trust.trust[1]: expected null or an object of scale, keep_end and samples '
     "(KeyError: 'scale')"),
    ({'trust': [None, None, {'scale': 0, 'keep_end': True}]},
     'observation_trust.trust[2]: expected null or an object of scale, keep_end and samples '
     '(TPProMPError: Trust: scale must be a finite number > 0, got 0)'),
    ({'trust': ['s=16', None, None]},
     'observation_trust.trust[0]: expected null or an object of scale, keep_end and samples, '
     "got 's=16'"),
    ({'trust': [{'scale': 1.0, 'keep_end': 'no'}, None, None]},
     'observation_trust.trust[0]: expected null or an object of scale, keep_end and samples '
     "(TPProMPError: Trust: keep_end must be a bool, got 'no')"),
    ({'mode_evidence': 'some'}, 'observation_trust.mode_evidence: expected one of '
                                "['all', 'latest'], got 'some'"),
    ({'mode_end': 1}, "observation_trust.mode_end: expected one of ['static', 'own'], got 1"),
])
def test_an_observation_trust_observe_cannot_read_is_refused(tmp_path, parts, changes, problem):
    """
    TRUST loads and observe reads it; with ``changes`` it is refused.

    Each loaded before; then every observe raised (an AttributeError, a KeyError, ...).
    """
    summary = json.loads(str(parts['meta']))['training_summary']
    loaded = load_model(write(tmp_path / 'trust.npz', parts,
                              meta_training_summary={**summary, TRUST_KEY: TRUST}), TPProMP)
    demo = pick_and_place(1, seed=9)[0]
    seen = loaded.observe(demo.frames, demo.times[:10] - demo.times[0], demo.states[:10])
    assert 0.05 < seen.phase < 0.2 and seen.trust == Trust(16.0, True, 1)  # fraction 0.1's
    table = {**TRUST, **changes} if isinstance(changes, dict) else changes
    path = write(tmp_path / 'bad.npz', parts, meta_training_summary={**summary, TRUST_KEY: table})
    load_fails(path, re.escape(f'{path}: meta.training_summary.{problem}'))


@pytest.mark.parametrize('key, value, problem', [
    ('durations_s', 'x', 'durations_s: expected a list of durations in [0.001, 86400.0] s, got '
                         "'x'"),  # was ValueError in observe
    ('durations_s', [2.0, -1.0], 'durations_s: expected a list of durations in [0.001, 86400.0] '
                                 's, got [2.0, -1.0]'),  # was PhaseError: phases not finite
    ('sample_period_s', 'x',
     "sample_period_s: expected a finite number > 0 (s), got 'x'"),  # was TypeError
    ('sample_period_s', float('nan'), 'sample_period_s: expected a finite number > 0 (s), got '
                                      'nan'),  # was ValueError: cannot convert NaN to integer
])
def test_training_durations_or_a_period_observe_cannot_read_are_refused(
        tmp_path, parts, key, value, problem):
    summary = json.loads(str(parts['meta']))['training_summary']
    assert summary['durations_s'] and summary['sample_period_s'] > 0  # as the fit stores them
    path = write(tmp_path / 'summary.npz', parts, meta_training_summary={**summary, key: value})
    load_fails(path, re.escape(f'{path}: meta.training_summary.{problem}'))


def test_metadata_that_disagrees_with_the_arrays_is_rejected_before_their_data_is_read(
        tmp_path, parts):
    load_fails(write(tmp_path / 'rbf.npz', parts,
                     meta_basis={'type': 'rbf+poly', 'n_rbf': 6, 'width': 0.2, 'poly_order': 1}),
               r'mean_w: shape \(1, 54\), expected \(1, 48\) from the metadata')


def _header_only_member(zf, name, shape):
    """Write a member whose .npy header declares ``shape`` float64, with no data after it."""
    with zf.open(name + '.npy', 'w') as w:
        np.lib.format.write_array_header_1_0(
            w, {'descr': '<f8', 'fortran_order': False, 'shape': shape})


def test_a_declared_size_beyond_the_limit_is_refused_without_allocating(tmp_path, parts):
    """
    The metadata declares a huge but consistent model.

    cov_w's header matches it; its 2.5 TB are never allocated.
    """
    meta = json.loads(str(parts['meta']))
    objects = [f'o{i}' for i in range(40)]
    meta.update(objects=objects, frames=[{'origin': o, 'target': None} for o in objects], dim=7,
                basis={'type': 'rbf+poly', 'n_rbf': 1000, 'width': 0.001, 'poly_order': 3})
    P, M = 7 * 40 * 1004, 7 * 40
    with zipfile.ZipFile(tmp_path / 'huge.npz', 'w') as zf:
        for name, value in (('meta', np.array(json.dumps(meta))), ('mixture_weights', np.ones(1)),
                            ('mean_w', np.zeros((1, P)))):
            with zf.open(name + '.npy', 'w') as w:
                np.lib.format.write_array(w, value)
        _header_only_member(zf, 'cov_w', (1, P, P))
        _header_only_member(zf, 'noise_var', (1, M))
    load_fails(tmp_path / 'huge.npz',
               rf'meta: weight dimension 7 dims x 40 frame\(s\) x 1004 basis functions = {P}, '
               rf'more than MAX_WEIGHTS = {limits.MAX_WEIGHTS}')


def test_a_weight_dimension_over_the_bound_is_refused_on_the_metadata_before_any_array(
        tmp_path, parts):
    """
    n_rbf 900 over 2 frames: a valid such file (deflated: 0.3 MB) took 6-8 s and 1.4 GB to load.

    Its members declare the right shapes (cov_w 235 MB, under the member limit) but hold no data:
    only the metadata is read.
    """
    meta = json.loads(str(parts['meta']))
    meta['basis'] = {'type': 'rbf+poly', 'n_rbf': 900, 'width': 1 / 900, 'poly_order': 3}
    P = 3 * 2 * 904
    assert P * P * 8 < limits.MAX_MEMBER_BYTES
    with zipfile.ZipFile(tmp_path / 'wide.npz', 'w') as zf:
        for name, value in (('meta', np.array(json.dumps(meta))), ('mixture_weights', np.ones(1))):
            with zf.open(name + '.npy', 'w') as w:
                np.lib.format.write_array(w, value)
        for name, shape in (('mean_w', (1, P)), ('cov_w', (1, P, P)), ('noise_var', (1, 6))):
            _header_only_member(zf, name, shape)
    load_fails(tmp_path / 'wide.npz',
               rf'meta: weight dimension 3 dims x 2 frame\(s\) x 904 basis functions = {P}, '
               rf'more than MAX_WEIGHTS = {limits.MAX_WEIGHTS} ')


def test_the_fit_refuses_a_weight_dimension_over_the_bound_before_fitting():
    demos = pick_and_place(4, seed=5)
    n_rbf = limits.MAX_WEIGHTS // 6 - 4  # 3-D, 2 frames: exactly the bound
    assert TPProMP.fit(demos, basis=Basis(n_rbf=n_rbf), learner='ridge').promp.n_weights == \
        limits.MAX_WEIGHTS
    with pytest.raises(TPProMPError, match=rf'model too large: weight dimension 3 dims x 2 '
                                           rf'frame\(s\) x {n_rbf + 5} basis functions'):
        TPProMP.fit(demos, basis=Basis(n_rbf=n_rbf + 1))
    # 6 such covariances (P = 2400) would not fit in a file member; 4 (n_components=None) do
    with pytest.raises(TPProMPError, match=rf'6 components of weight dimension .* = 2400: their '
                                           rf'covariances take {6 * 2400**2 * 8} bytes, more '
                                           rf'than the {limits.MAX_MEMBER_BYTES}'):
        TPProMP.fit(demos, basis=Basis(n_rbf=n_rbf), n_components=6)


def test_save_never_replaces_a_model_by_one_the_loader_refuses(tmp_path, model):
    path = tmp_path / 'model.npz'
    save_model(model, path)
    before = path.read_bytes()
    bloated = TPProMP(model.components, model.mixture_weights, model.frames, model.object_names,
                      model.dim, model.duration, model.up,
                      {'note': 'x' * (model_file.MAX_META_CHARS + 1)})
    with pytest.raises(ModelFileError, match=r'model.npz: not replaced: the model written would '
                                             r'not load \(meta: \d+ characters, more than '):
        save_model(bloated, path)
    assert path.read_bytes() == before and os.listdir(tmp_path) == ['model.npz']


def test_a_mangled_npy_header_is_a_model_file_error(tmp_path, parts):
    """
    A header whose dict does not parse is a ModelFileError.

    numpy raises tokenize.TokenError or SyntaxError on it.
    """
    header = b"{'descr': '<f8', 'fortran_order': False, 'shape': (3, "
    header += b' ' * (63 - 10 - len(header)) + b'\n'
    with zipfile.ZipFile(tmp_path / 'mangled.npz', 'w') as zf:
        for name in ('meta', 'mixture_weights', 'mean_w', 'cov_w'):
            with zf.open(name + '.npy', 'w') as w:
                np.lib.format.write_array(w, parts[name])
        with zf.open('noise_var.npy', 'w') as w:
            w.write(b'\x93NUMPY\x01\x00' + struct.pack('<H', len(header)) + header)
    load_fails(tmp_path / 'mangled.npz', 'not a readable tp_promp_ros model file')


def _repacked(source, path, compression, damaged=False, encrypted=False):
    """
    Write the members of ``source`` to ``path`` with ``compression``.

    damaged: 40 bytes of the first member's (meta's) data inverted; encrypted: every member
    flagged encrypted in the central directory.
    """
    with zipfile.ZipFile(source) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    with zipfile.ZipFile(path, 'w', compression) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    raw = bytearray(path.read_bytes())
    if damaged:
        start = 30 + sum(struct.unpack_from('<HH', raw, 26))  # after its local header
        raw[start + 10:start + 50] = bytes(b ^ 0xFF for b in raw[start + 10:start + 50])
    at = raw.find(b'PK\x01\x02')
    while encrypted and at >= 0:
        raw[at + 8] |= model_file.ENCRYPTED_FLAG
        at = raw.find(b'PK\x01\x02', at + 4)
    path.write_bytes(bytes(raw))
    return path


@pytest.mark.parametrize('compression, damaged, encrypted, how', [
    (zipfile.ZIP_DEFLATED, False, False, 'compressed (zip method 8)'),  # valid, yet refused
    (zipfile.ZIP_DEFLATED, True, False, 'compressed (zip method 8)'),  # was zlib.error
    (zipfile.ZIP_LZMA, False, False, 'compressed (zip method 14)'),
    (zipfile.ZIP_LZMA, True, False, 'compressed (zip method 14)'),  # was _lzma.LZMAError
    (zipfile.ZIP_STORED, False, True, 'encrypted'),  # was RuntimeError: password required
])
def test_a_compressed_or_encrypted_member_is_refused_before_it_is_read(
        tmp_path, parts, compression, damaged, encrypted, how):
    """Only members stored as save_model writes them are read: no decompressor's own errors."""
    path = _repacked(write(tmp_path / 'good.npz', parts), tmp_path / 'repacked.npz', compression,
                     damaged, encrypted)
    load_fails(path, re.escape(f"{path}: meta: {how}; a model file's members are stored "
                               'uncompressed and unencrypted, as save_model writes them'))


@pytest.fixture(scope='module')
def bomb(parts, tmp_path_factory):
    """Write a valid model file plus a deflated 1.5 GB array of zeros (1.6 MB on disk)."""
    path = tmp_path_factory.mktemp('bomb') / 'bomb.npz'
    write(path, parts)
    n = 1536 * 2 ** 20 // 8
    chunk = bytes(2 ** 20)
    with zipfile.ZipFile(path, 'a', compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        with zf.open('padding.npy', 'w', force_zip64=True) as w:
            np.lib.format.write_array_header_1_0(
                w, {'descr': '<f8', 'fortran_order': False, 'shape': (n,)})
            for _ in range(n * 8 // len(chunk)):
                w.write(chunk)
    return path


def test_an_extra_member_is_refused_and_never_read(bomb):
    assert os.path.getsize(bomb) < 10 * 2 ** 20
    # KiB, the process' peak so far
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.monotonic()
    load_fails(bomb, r"member\(s\) \['padding'\] are not part of model format version \d")
    assert time.monotonic() - t0 < 1.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak < 100 * 1024


def test_missing_members_and_non_float_arrays_are_rejected(tmp_path, parts):
    load_fails(write(tmp_path / 'missing.npz', parts, noise_var=None),
               r"array\(s\) \['noise_var'\] missing")
    load_fails(write(tmp_path / 'ints.npz', parts, noise_var=parts['noise_var'].astype(np.int64)),
               r'noise_var: dtype int64, expected float64')
    np.savez(tmp_path / 'pickle.npz', meta=parts['meta'], mixture_weights=parts['mixture_weights'],
             mean_w=np.full((1, 54), None, dtype=object), cov_w=parts['cov_w'],
             noise_var=parts['noise_var'])
    load_fails(tmp_path / 'pickle.npz', r'mean_w: dtype object, expected float64')


def test_a_path_with_a_null_byte_is_a_model_file_error(tmp_path):
    """Before: ValueError (embedded null byte) from os.path.realpath."""
    with pytest.raises(ModelFileError, match=re.escape(
            "'a\\x00b.npz': not a file name (embedded null byte); not loaded")):
        model_file.trusted_path('a\x00b.npz', str(tmp_path))


def test_a_fifo_is_refused_at_once_instead_of_blocking(tmp_path):
    fifo = tmp_path / 'model.npz'
    os.mkfifo(fifo)
    outcome = []

    def load():
        try:
            load_model(fifo, TPProMP)
        except ModelFileError as e:
            outcome.append(str(e))

    t = threading.Thread(target=load, daemon=True)
    t.start()
    t.join(5.0)
    if t.is_alive():  # it blocked in open(): release it before failing
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        t.join(5.0)
    assert outcome and 'is a FIFO, not a regular file; not read' in outcome[0]


def test_devices_and_directories_are_refused(tmp_path):
    load_fails('/dev/zero', 'is a character device, not a regular file')
    load_fails(tmp_path, 'is a directory, not a regular file')


def test_save_never_replaces_something_that_is_not_a_regular_file(tmp_path, model):
    fifo = tmp_path / 'model.npz'
    os.mkfifo(fifo)
    with pytest.raises(ModelFileError,
                       match='exists and is not a regular file \\(a FIFO\\); not replaced'):
        save_model(model, fifo)
    assert os.path.exists(fifo) and not os.path.isfile(fifo)


def test_a_write_removes_only_its_own_stale_temp_files(tmp_path, model):
    """Before, every unlocked '.m.npz.*.tmp' went: a user's file, the temp files of m.npz.x."""
    stale = '.m.npz.tp_promp_ros-save.k3x_9q2a.tmp'  # a killed writer's: no lock on it
    others = ['.m.npz.backup.tmp', '.m.npz.x.tp_promp_ros-save.k3x_9q2a.tmp',
              '.m.npz.tp_promp_ros-save.notes.old.tmp', 'm.npz.tmp']
    for name in (stale, *others):
        (tmp_path / name).write_text('keep')
    save_model(model, tmp_path / 'm.npz')
    assert sorted(os.listdir(tmp_path)) == sorted(['m.npz', *others])


def test_save_never_replaces_a_symlink_nor_follows_it(tmp_path, model):
    """
    A symlink is refused as it is.

    Before, a link to a file became a regular file (its target left as it was), a dangling
    one raised FileNotFoundError, a loop OSError (ELOOP).
    """
    target = tmp_path / 'target.npz'
    target.write_bytes(b'the target')
    links = {'link.npz': 'target.npz', 'dangling.npz': 'nowhere.npz', 'loop.npz': 'loop.npz'}
    for name, to in links.items():
        os.symlink(to, tmp_path / name)
        with pytest.raises(ModelFileError, match=re.escape(
                f'{tmp_path / name}: exists and is not a regular file (a symlink); not replaced')):
            save_model(model, tmp_path / name)
        assert os.readlink(tmp_path / name) == to
    assert target.read_bytes() == b'the target'
    assert sorted(os.listdir(tmp_path)) == sorted(['target.npz', *links])


WRITER = """
import os, sys, time
from tp_promp_ros.core.basis import Basis
from tp_promp_ros.datasets.synthetic import pick_and_place
from tp_promp_ros.core.model_file import save_model
from tp_promp_ros.core.tppromp import TPProMP
model = TPProMP.fit(pick_and_place(4, seed=5), basis=Basis(n_rbf=4), learner='ridge')
def stuck(fd):                     # the data is written: announce it and hang before the rename
    print('WRITING', flush=True)
    time.sleep(60)
os.fsync = stuck
save_model(model, sys.argv[1])
"""


def test_a_write_killed_midway_leaves_the_old_model_and_the_next_write_removes_its_temp_file(
        tmp_path, model):
    path = tmp_path / 'model.npz'
    save_model(model, path)
    before = path.read_bytes()
    writer = subprocess.Popen([sys.executable, '-c', WRITER, str(path)], stdout=subprocess.PIPE,
                              text=True, cwd=REPO)
    try:
        assert writer.stdout.readline().strip() == 'WRITING'
        temps = [n for n in os.listdir(tmp_path) if n.endswith('.tmp')]
        assert len(temps) == 1 and re.fullmatch(r'\.model\.npz\.tp_promp_ros-save\.\w+\.tmp',
                                                temps[0])
        # A live writer's temp file is left alone by another writer's clean-up ...
        assert model_file.remove_stale_temps(str(path)) == []
        writer.send_signal(signal.SIGKILL)
        writer.wait(10)
    finally:
        writer.kill()
        writer.stdout.close()
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == sorted(['model.npz', *temps])
    # ... and the dead writer's is removed by the next write.
    save_model(model, path)
    assert sorted(os.listdir(tmp_path)) == ['model.npz']
    load_model(path, TPProMP)
