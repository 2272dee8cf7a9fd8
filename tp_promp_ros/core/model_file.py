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
The model file: one .npz holding a fitted TP-ProMP (format 'tp_promp_ros.model').

Members (each an .npy array in the zip):

- ``meta``: a JSON string: format, version, objects, frames and their frame set
  ('objects', 'selected' or 'all'; since version 3), up axis, state dimension
  and layout, basis, duration (s), units, training summary;
- ``mixture_weights`` (C,), ``mean_w`` (C, P), ``cov_w`` (C, P, P),
  ``noise_var`` (C, M) with M = dim x frames and P = M x basis functions
  (version 1: one component, no mixture_weights, mean_w (P,), cov_w (P, P),
  noise_var (M,)).  Versions 1 and 2 still load; their frame set is read off the frames.

Positions in metres, time in seconds, quaternions (x, y, z, w).

Writes are atomic (temp file in the same folder + rename; temp files that an
interrupted writer left behind are removed by the next write).  Reads trust
nothing in the file: only regular files are opened (a FIFO or a device is
refused before anything blocks), no pickles, no member the format does not
define, no member compressed or encrypted (save_model stores them uncompressed),
every member's size is checked against the shape the metadata implies before
its data is read, and every value is checked (finite, covariances symmetric
and positive definite, noise variances positive, duration in range, an up axis
that normalises, a training summary :func:`.observe.observe` can read).  Anything
else raises :class:`ModelFileError` naming the file and the field, and nothing
is half-loaded.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import re
import stat
import tempfile
import tokenize
from typing import Any, BinaryIO, Callable, IO, TYPE_CHECKING
import zipfile

import numpy as np

from .basis import Basis
from .demos import MAX_DURATION_S, MIN_DURATION_S, real_number
from .errors import FrameError, ModelFileError, TPProMPError
from .frames import unit_up
from .limits import MAX_MEMBER_BYTES, weight_dimension_problem
from .observe import summary_problem
from .promp import ProMP

if TYPE_CHECKING:  # tppromp imports this module
    from .tppromp import TPProMP

MODEL_FORMAT = 'tp_promp_ros.model'
MODEL_VERSION = 3
STATE_LAYOUTS = {3: 'position x y z [m]', 7: 'position x y z [m] + quaternion x y z w'}
#: The array members each format version defines (besides ``meta``), in reading order.
MEMBERS = {
    1: ('mean_w', 'cov_w', 'noise_var'),
    2: ('mixture_weights', 'mean_w', 'cov_w', 'noise_var'),
    3: ('mixture_weights', 'mean_w', 'cov_w', 'noise_var'),
}
#: Largest ``meta`` JSON string (characters) and whole file (bytes).
MAX_META_CHARS = 4 * 2**20
MAX_FILE_BYTES = 2**30
#: Bounds on what the metadata may declare, so no shape derived from it is absurd.
MAX_OBJECTS, MAX_COMPONENTS, MAX_RBF = 64, 64, 1000
#: A covariance is symmetric when max |C - C^T| <= SYMMETRY_RTOL * max |C|.
SYMMETRY_RTOL = 1e-8
#: A write to ``folder/name`` goes to the temp file ``folder/.name`` + TEMP_MARKER + mkstemp's
#: random letters, digits and '_' + TEMP_SUFFIX; a clean-up removes names of that shape only.
TEMP_MARKER, TEMP_SUFFIX = '.tp_promp_ros-save.', '.tmp'
#: Keys of the training summary that time the training, not the model: not written, so the
#: same demos and settings give the same file, byte for byte (the learner's log says the times).
TIMING_KEYS = frozenset({'seconds'})
#: The date of every archive member, zip's earliest: np.savez dates them when written.
MEMBER_DATE = (1980, 1, 1, 0, 0, 0)
#: Bit 0 of a zip member's general purpose flags: the member is encrypted.
ENCRYPTED_FLAG = 0x1


# -- writing
# ----------------------------------------------------------------------------------------
def save_model(model: TPProMP, path: str | os.PathLike[str]) -> str:
    """
    Write a TPProMP to one .npz file atomically (temp file in the same folder + rename).

    Returns the path.

    An existing ``path`` that is not a regular file (a directory, FIFO,
    device, symlink: the rename would replace the link, not the file it names)
    is never replaced, nor is any file by one that :func:`load_model` refuses
    (the temp file is loaded before the rename): :class:`ModelFileError`.  A
    caller that means a symlink's target saves to the resolved path.
    The same model gives the same bytes: the summary's timings (:data:`TIMING_KEYS`) are
    left out and every member is dated :data:`MEMBER_DATE`.
    """
    meta = {
        'format': MODEL_FORMAT,
        'version': MODEL_VERSION,
        'objects': list(model.object_names),
        'frames': [{'name': f.name, 'origin': f.origin, 'target': f.target} for f in model.frames],
        'frame_set': model.frame_set,
        'up': list(model.up),
        'dim': model.dim,
        'state_layout': STATE_LAYOUTS[model.dim],
        'duration_s': model.duration,
        'basis': model.basis.to_dict(),
        'units': {'position': 'm', 'time': 's', 'quaternion': 'x y z w'},
        'training_summary': _untimed(model.summary),
    }
    arrays: dict[str, Any] = {
        'meta': np.array(json.dumps(meta)),
        'mixture_weights': model.mixture_weights,
        'mean_w': np.stack([c.mean for c in model.components]),
        'cov_w': np.stack([c.cov for c in model.components]),
        'noise_var': np.stack([c.noise_var for c in model.components]),
    }
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not path or path.endswith(os.sep):
        raise ModelFileError(f'{path!r}: not a file name; nothing written')
    if not os.path.isdir(folder):
        raise ModelFileError(f'{path}: its folder {folder} does not exist; nothing written')
    mode = 0o644
    if os.path.lexists(path):
        st = os.lstat(path)  # the name itself: os.stat would look through a symlink
        if not stat.S_ISREG(st.st_mode):
            raise ModelFileError(
                f'{path}: exists and is not a regular file ({_kind(st.st_mode)}); not replaced'
            )
        mode = st.st_mode & 0o777
    remove_stale_temps(path)
    fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=TEMP_SUFFIX, dir=folder)
    f = os.fdopen(fd, 'wb')
    try:
        # Held until the rename is done: a later writer removes only temp files nobody holds.
        fcntl.flock(fd, fcntl.LOCK_EX)
        _write_npz(f, arrays)
        f.flush()
        os.fsync(fd)
        os.fchmod(fd, mode)
        try:
            load_model(tmp, type(model))
        except ModelFileError as e:
            raise ModelFileError(
                f'{path}: not replaced: the model written would not load '
                f'({str(e).removeprefix(tmp + ": ")})'
            ) from None
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        f.close()
    return path


def _untimed(value: Any) -> Any:
    """Return a summary (dicts and lists, any depth) without its :data:`TIMING_KEYS`."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, (list, tuple)):
        return [_untimed(v) for v in value]
    return value


def _write_npz(f: IO[bytes], arrays: dict[str, Any]) -> None:
    """Write ``arrays`` as np.savez lays them out, one stored .npy member each, dated alike."""
    with zipfile.ZipFile(f, 'w', zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, value in arrays.items():
            info = zipfile.ZipInfo(f'{name}.npy', MEMBER_DATE)
            with zf.open(info, 'w', force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def _temp_prefix(path: str) -> str:
    return '.' + os.path.basename(path) + TEMP_MARKER


def remove_stale_temps(path: str) -> list[str]:
    """
    Delete the temp files of writes to ``path`` that no live writer holds (flock).

    Their names.

    A writer killed mid-write (SIGKILL, power loss) leaves its temp file; its
    lock died with it.  A temp file a running writer holds is left alone, and
    so is any name not of the temp files' shape (:data:`TEMP_MARKER`): a
    user's ``.model.npz.backup.tmp``, the temp files of ``model.npz.old``.
    """
    folder = os.path.dirname(os.path.abspath(path))
    shape = re.compile(re.escape(_temp_prefix(path)) + '[a-z0-9_]+' + re.escape(TEMP_SUFFIX))
    removed = []
    for name in os.listdir(folder):
        if not shape.fullmatch(name):
            continue
        temp_path = os.path.join(folder, name)
        try:
            fd = os.open(temp_path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
        except OSError:
            continue
        try:
            st = os.fstat(fd)
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            # Still the same file under that name (not renamed into place meanwhile): remove it.
            if (
                stat.S_ISREG(st.st_mode)
                and os.stat(temp_path, follow_symlinks=False).st_ino == st.st_ino
            ):
                os.unlink(temp_path)
                removed.append(name)
        except OSError:
            pass
        finally:
            os.close(fd)
    return removed


# -- reading
# ----------------------------------------------------------------------------------------
def _kind(mode: int) -> str:
    for test, kind in (
        (stat.S_ISDIR, 'a directory'),
        (stat.S_ISFIFO, 'a FIFO'),
        (stat.S_ISCHR, 'a character device'),
        (stat.S_ISBLK, 'a block device'),
        (stat.S_ISSOCK, 'a socket'),
        (stat.S_ISLNK, 'a symlink'),
    ):
        if test(mode):
            return kind
    return 'a regular file' if stat.S_ISREG(mode) else 'not a regular file'


def open_regular_file(path: str | os.PathLike[str], max_bytes: int = MAX_FILE_BYTES) -> BinaryIO:
    """
    ``path`` opened for binary reading if it is a regular file of at most ``max_bytes``.

    Else ModelFileError.

    The file is opened non-blocking and checked on the open descriptor, so a
    FIFO never blocks the caller and a swap after the check changes nothing.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise ModelFileError(f'{path}: no such model file') from None
    except OSError as e:
        raise ModelFileError(f'{path}: cannot be opened ({e.strerror})') from None
    st = os.fstat(fd)
    problem = None
    if not stat.S_ISREG(st.st_mode):
        problem = f'is {_kind(st.st_mode)}, not a regular file'
    elif st.st_size > max_bytes:
        problem = f'is {st.st_size} bytes, more than the {max_bytes} a model file may have'
    if problem:
        os.close(fd)
        raise ModelFileError(f'{path}: {problem}; not read')
    return os.fdopen(fd, 'rb')


def trusted_path(path: str | os.PathLike[str], directory: str | None) -> str:
    """
    ``path`` resolved (symlinks followed) if it lies inside ``directory`` (resolved too).

    Else ModelFileError.

    The trust rule of the nodes: whoever may write to ``directory`` chooses the
    models; a path naming anything outside it -- directly, through '..' or
    through a symlink -- is refused.
    """
    if not directory:
        raise ModelFileError(
            f'{path}: no model directory is configured, so no model file is trusted'
        )
    root = os.path.realpath(directory)
    try:
        real = os.path.realpath(os.path.join(root, os.fspath(path)))
    except ValueError as e:  # a null byte: no file has such a name
        raise ModelFileError(f'{path!r}: not a file name ({e}); not loaded') from None
    if os.path.commonpath([root, real]) != root or real == root:
        raise ModelFileError(
            f'{path}: resolves to {real}, outside the model directory {root}; not loaded'
        )
    return real


def load_model(path: str | os.PathLike[str], model_cls: type[TPProMP]) -> TPProMP:
    """
    Read and validate a model file (format version 1 to 3) into a ``model_cls`` (TPProMP).

    Anything unreadable, inconsistent or out of range raises
    :class:`ModelFileError` naming the file and the field; nothing is half-loaded.
    """
    path = os.fspath(path)
    with open_regular_file(path) as f:
        try:
            with zipfile.ZipFile(f) as zf:
                return _read(zf, model_cls)
        except _Invalid as e:
            raise ModelFileError(f'{path}: {e}') from None
        except (
            zipfile.BadZipFile,
            zipfile.LargeZipFile,
            OSError,
            EOFError,
            ValueError,
            NotImplementedError,
            SyntaxError,
            tokenize.TokenError,
        ) as e:  # the last two: numpy parsing a mangled .npy header
            raise ModelFileError(
                f'{path}: not a readable tp_promp_ros model file ({type(e).__name__}: {e})'
            ) from None


class _Invalid(Exception):
    """
    A problem found in a model file.

    The text names the field (the path is added by load_model).
    """


def _read_members(zf: zipfile.ZipFile) -> dict[str, Any]:
    """Return the validated meta of an archive whose members are those of its format version."""
    names = zf.namelist()
    if len(names) != len(set(names)):
        raise _Invalid('duplicate members in the archive')
    members = {n[:-4] for n in names if n.endswith('.npy')}
    if len(members) != len(names) or 'meta' not in members:
        raise _Invalid(f'not a {MODEL_FORMAT} file (members {sorted(names)[:8]})')
    meta = _read_meta(zf)
    version = meta['version']
    extra = sorted(members - {'meta', *MEMBERS[version]})
    missing = [m for m in MEMBERS[version] if m not in members]
    if extra:
        raise _Invalid(f'member(s) {extra} are not part of model format version {version}')
    if missing:
        raise _Invalid(f'array(s) {missing} missing')
    return meta


def _read_weights(zf: zipfile.ZipFile, version: int) -> np.ndarray:
    """Return the mixture weights (C,) (version 1: one component, weight 1)."""
    if version == 1:
        return np.ones(1)
    weights = _read_array(
        zf,
        'mixture_weights',
        lambda shape: len(shape) == 1 and 1 <= shape[0] <= MAX_COMPONENTS,
        f'(C,) with 1 <= C <= {MAX_COMPONENTS}',
    )
    if np.any(weights < 0) or abs(weights.sum() - 1.0) > 1e-6:
        raise _Invalid(f'mixture_weights: must be >= 0 and sum to 1, got {weights.tolist()}')
    return weights


def _read(zf: zipfile.ZipFile, model_cls: type[TPProMP]) -> TPProMP:
    meta = _read_members(zf)
    version = meta['version']
    basis, dim, objects, frames, up, duration = _check_meta(meta)
    frame_set = None  # versions 1, 2: read off the frames by the model
    if version >= 3:
        frame_set = _field(
            meta, 'frame_set', lambda v: isinstance(v, str) and v, 'a frame set name'
        )
    problem = weight_dimension_problem(dim, len(frames), basis.n_features)
    if problem:
        raise _Invalid(f'meta: {problem}')
    M = dim * len(frames)
    P = M * basis.n_features
    weights = _read_weights(zf, version)
    C, lead = len(weights), (() if version == 1 else (len(weights),))
    means = _read_array(zf, 'mean_w', (*lead, P)).reshape(C, P)
    covs = _read_array(zf, 'cov_w', (*lead, P, P)).reshape(C, P, P)
    noise = _read_array(zf, 'noise_var', (*lead, M)).reshape(C, M)
    _check_gaussians(means, covs, noise)
    try:
        components = [ProMP(basis, mu, S, nv) for mu, S, nv in zip(means, covs, noise)]
        return model_cls(
            components,
            weights,
            frames,
            objects,
            dim,
            duration,
            up,
            meta.get('training_summary'),
            frame_set,
        )
    except TPProMPError as e:
        raise _Invalid(f'inconsistent model contents ({e})') from None
    except TypeError as e:  # a model_cls whose constructor is not TPProMP's
        name = getattr(model_cls, '__name__', repr(model_cls))
        raise _Invalid(f'model_cls {name} does not take the arguments of TPProMP ({e})') from None


def _member(zf: zipfile.ZipFile, name: str) -> tuple[IO[bytes], Any, bool, np.dtype[Any]]:
    """
    Open member ``name``.npy.

    (file, shape, fortran order, dtype) from its header, data not read yet.  Only a member
    stored as :func:`save_model` stores it, uncompressed and unencrypted, is opened: a
    decompressor or a password check would fail on a mangled one with errors of its own.
    """
    info = zf.getinfo(name + '.npy')
    encrypted = info.flag_bits & ENCRYPTED_FLAG
    if encrypted or info.compress_type != zipfile.ZIP_STORED:
        how = 'encrypted' if encrypted else f'compressed (zip method {info.compress_type})'
        raise _Invalid(f"{name}: {how}; a model file's members are stored uncompressed and "
                       'unencrypted, as save_model writes them')
    f = zf.open(info)
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
    else:
        raise _Invalid(f'{name}: unsupported .npy version {version}')
    return f, shape, fortran, dtype


def _data(
    f: IO[bytes], name: str, shape: tuple[int, ...], fortran: bool, dtype: np.dtype[Any]
) -> np.ndarray:
    """
    Return the array data after the header.

    Exactly prod(shape) items, nothing after them (so the CRC is checked).
    """
    nbytes = math.prod(shape) * dtype.itemsize
    raw = f.read(nbytes)
    if len(raw) != nbytes or f.read(1):
        raise _Invalid(f'{name}: data size does not match its header (shape {shape})')
    return np.frombuffer(raw, dtype=dtype).reshape(shape, order='F' if fortran else 'C')


def _read_meta(zf: zipfile.ZipFile) -> dict[str, Any]:
    f, shape, fortran, dtype = _member(zf, 'meta')
    with f:
        if shape != () or dtype.kind != 'U':
            raise _Invalid(
                f'meta: expected a JSON string, got an array of {dtype} with shape {shape}'
            )
        if dtype.itemsize // 4 > MAX_META_CHARS:
            raise _Invalid(f'meta: {dtype.itemsize // 4} characters, more than {MAX_META_CHARS}')
        text = str(_data(f, 'meta', shape, fortran, dtype)[()])
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as e:
        raise _Invalid(f'meta: not valid JSON ({type(e).__name__}: {e})') from None
    if not isinstance(meta, dict) or meta.get('format') != MODEL_FORMAT:
        raise _Invalid(f'not a {MODEL_FORMAT} file')
    version = meta.get('version')
    if not (isinstance(version, int) and not isinstance(version, bool) and version in MEMBERS):
        raise _Invalid(
            f'model format version {version!r} is not supported '
            f'(this build reads versions 1 to {MODEL_VERSION})'
        )
    return meta


def _read_array(
    zf: zipfile.ZipFile,
    name: str,
    expected: tuple[int, ...] | Callable[[tuple[int, ...]], bool],
    description: str | None = None,
) -> np.ndarray:
    """
    Float array member ``name``.

    ``expected`` is its exact shape or a predicate on the header's shape.
    """
    f, shape, fortran, dtype = _member(zf, name)
    with f:
        ok = expected(shape) if callable(expected) else shape == tuple(expected)
        if not ok:
            raise _Invalid(
                # a predicate always comes with a description
                f'{name}: shape {shape}, expected'
                f' {description or tuple(expected)} from the metadata'  # type: ignore[arg-type]
            )
        if dtype.kind != 'f' or dtype.itemsize != 8:
            raise _Invalid(f'{name}: dtype {dtype}, expected float64')
        if math.prod(shape) * 8 > MAX_MEMBER_BYTES:
            raise _Invalid(
                f'{name}: {math.prod(shape) * 8} bytes, more than the {MAX_MEMBER_BYTES} a member'
                ' may have'
            )
        a = _data(f, name, shape, fortran, dtype).astype(float)
    if not np.all(np.isfinite(a)):
        at = tuple(int(i) for i in np.unravel_index(np.argmin(np.isfinite(a)), a.shape))
        raise _Invalid(f'{name}: not finite at index {at}')
    return a


def _field(
    meta: dict[str, Any], key: str, check: Callable[[Any], Any], expected: str
) -> Any:
    if key not in meta:
        raise _Invalid(f'meta.{key}: missing')
    value = meta[key]
    if not check(value):
        raise _Invalid(f'meta.{key}: expected {expected}, got {value!r:.200}')
    return value


def _is_number(v: Any) -> bool:
    return (x := real_number(v)) is not None and math.isfinite(x)


def _is_axis(v: Any) -> bool:
    """Tell whether ``v`` is an up axis a paired frame normalises (:func:`.frames.unit_up`)."""
    try:
        unit_up(v)
    except FrameError:
        return False
    return True


def _is_names(v: Any) -> bool:
    return (
        isinstance(v, list)
        and 1 <= len(v) <= MAX_OBJECTS
        and len(set(map(str, v))) == len(v)
        and all(isinstance(n, str) and n for n in v)
    )


def _check_meta(
    meta: dict[str, Any],
) -> tuple[Basis, int, list[str], list[tuple[str, ...]], list[float], float]:
    """
    Return (basis, dim, objects, frames, up, duration) from a validated ``meta``.

    The frames come as (origin, target) tuples.
    """
    dim = _field(
        meta,
        'dim',
        lambda v: isinstance(v, int) and not isinstance(v, bool) and v in STATE_LAYOUTS,
        'state dimension 3 or 7',
    )
    duration = _field(
        meta,
        'duration_s',
        lambda v: _is_number(v) and MIN_DURATION_S <= v <= MAX_DURATION_S,
        f'a duration in [{MIN_DURATION_S}, {MAX_DURATION_S}] s',
    )
    up = meta.get('up', [0.0, 0.0, 1.0])
    if not (isinstance(up, list) and len(up) == 3 and all(map(_is_number, up)) and _is_axis(up)):
        raise _Invalid(
            f'meta.up: expected 3 finite numbers of a norm > 0 and finite, got {up!r:.200}'
        )
    _check_summary(meta)
    basis = _check_basis(meta)
    objects, frames = _check_frames(meta)
    return basis, dim, objects, frames, up, duration


def _check_summary(meta: dict[str, Any]) -> None:
    """Check meta.training_summary is an object and what observe reads of it is readable."""
    summary = meta.get('training_summary')
    if summary is not None and not isinstance(summary, dict):
        raise _Invalid(f'meta.training_summary: expected an object, got {type(summary).__name__}')
    problem = summary and summary_problem(summary)
    if problem:
        raise _Invalid(f'meta.training_summary.{problem}')


def _check_basis(meta: dict[str, Any]) -> Basis:
    """Return the Basis of meta.basis."""
    spec = _field(
        meta,
        'basis',
        lambda v: isinstance(v, dict)
        and isinstance(v.get('n_rbf'), int)
        and not isinstance(v.get('n_rbf'), bool)
        and 0 <= v['n_rbf'] <= MAX_RBF,
        f'a basis with 0 <= n_rbf <= {MAX_RBF}',
    )
    try:
        basis = Basis.from_dict(spec)
    except (TPProMPError, KeyError, TypeError, ValueError, OverflowError) as e:
        # OverflowError: an int width beyond the floats' range
        raise _Invalid(f'meta.basis: {type(e).__name__}: {e}') from None
    return basis


def _check_frames(meta: dict[str, Any]) -> tuple[list[str], list[tuple[str, ...]]]:
    """Return (objects, frames as (origin, target) tuples) of meta."""
    if meta['version'] == 1:
        objects = _field(meta, 'frame_names', _is_names, f'1 to {MAX_OBJECTS} distinct names')
        return objects, [(n,) for n in objects]
    objects = _field(meta, 'objects', _is_names, f'1 to {MAX_OBJECTS} distinct names')

    def frame_ok(f: Any) -> bool:
        return (
            isinstance(f, dict)
            and f.get('origin') in objects
            and (
                f.get('target') is None or (f['target'] in objects and f['target'] != f['origin'])
            )
        )

    frames = _field(
        meta,
        'frames',
        lambda v: isinstance(v, list) and 1 <= len(v) <= MAX_OBJECTS and all(map(frame_ok, v)),
        'a list of frames {origin, target} over the objects',
    )
    return objects, [(f['origin'], f.get('target')) for f in frames]


def _check_gaussians(means: np.ndarray, covs: np.ndarray, noise: np.ndarray) -> None:
    """Check every weight covariance is symmetric positive definite and every noise is > 0."""
    for c, S in enumerate(covs):
        asym = float(np.abs(S - S.T).max())
        if asym > SYMMETRY_RTOL * float(np.abs(S).max()):
            raise _Invalid(f'cov_w[{c}]: not symmetric (max |C - C^T| = {asym:.3g})')
        try:
            np.linalg.cholesky(0.5 * (S + S.T))
        except np.linalg.LinAlgError:
            raise _Invalid(f'cov_w[{c}]: not positive definite') from None
    if np.any(noise <= 0):
        c, m = np.argwhere(noise <= 0)[0]
        raise _Invalid(f'noise_var[{c}][{m}]: must be a positive variance, got {noise[c, m]}')
