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
The fold fits of a validation (:func:`.auto.validate`) in worker processes.

A fold fit is independent of every other: the candidate fit on a fold's training set and
scored on its held-out demos (:func:`.auto.fold_fit_error`, which the serial validation calls
itself).  :class:`FoldWorkers` runs a round's fits in ``workers`` processes as the validation
finds them (its own work, preprocessing and frame selection, goes on meanwhile), started with
'spawn' (a fork of a process with DDS threads, as the learner node, is not safe) at a lower
scheduling priority (:data:`NICENESS`), so the predictor and the learner's own executor on the
same machine keep theirs (a script that validates so must keep its own work under
``if __name__ == '__main__':``, as every 'spawn' worker imports it).  A fit gives the same
numbers in a worker as in the caller (the same code on the same arrays, one BLAS thread each):
the fold errors are bit-identical to the serial validation's, and so is the choice.

A process going away (the learner node on SIGINT, its training abandoned) calls
:func:`stop_all` first: the workers of every validation are killed and their pools take no
more fits.
"""

from concurrent.futures import CancelledError, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
import multiprocessing
import os
import threading
import time
from typing import Any, Callable, Hashable, Mapping, Sequence
import weakref

import numpy as np

from .demos import Demo
from .errors import TPProMPError
from .frame_sets import FrameCache

#: fold_fit_error(model_cls, candidate, train, held_out, phases, options) -> error (m)
FoldFit = Callable[[Any, Any, Sequence[Demo], Sequence[Demo], np.ndarray, Mapping[str, Any]],
                   float]

#: Niceness added to the workers: training yields the cores to whatever else the cell runs.
NICENESS = 10

#: A worker's copy of the validation's demos (sent once, at its start), its training sets (the
#: first copy it received of each) and frame cache: its fits share the demos' frames as the
#: serial validation's do, across folds too where the training sets are the demos as given.
_worker_demos: list[Demo] = []
_worker_sets: dict[Hashable, list[Demo]] = {}
_worker_cache = FrameCache()


#: Held while a pool takes a fit (its first starts the workers) and while :func:`stop_all` runs.
_taking = threading.Lock()
#: Every pool open now, for :func:`stop_all`.
_open: 'weakref.WeakSet[FoldWorkers]' = weakref.WeakSet()
#: Set by :func:`stop_all`: a pool opened after it is stopped from the start.
_all_stopped = threading.Event()


def stop_all() -> None:
    """
    Stop every pool, open or opened later: workers killed, no more fits (their calls say why).

    For a process about to exit with a validation running in another thread, which it
    abandons: its exit then waits for no fit, and no worker is left to start (one whose start
    was cut off by the exit printed a traceback: its queue's semaphore was gone).
    """
    with _taking:
        _all_stopped.set()
        for workers in list(_open):
            workers.stopped = True
            for process in list(workers._pool._processes.values()):  # the executor's own record
                process.kill()
            workers._pool.shutdown(wait=False, cancel_futures=True)


def _stopped() -> tuple[float, str, float]:
    """Return the (error, failure, seconds) of a fit :func:`stop_all` cancelled or refused."""
    return np.nan, 'auto: stopped: the process is going away', 0.0


def _start_worker(demos: list[Demo]) -> None:
    if hasattr(os, 'nice'):  # not on Windows
        os.nice(NICENESS)
    _worker_demos[:] = demos


def _resolved(demos: Sequence[Demo | int]) -> list[Demo]:
    """Return demos sent as themselves or as indices into the worker's demos."""
    return [_worker_demos[d] if isinstance(d, int) else d for d in demos]


def _worker_fit(
    job: tuple[Any, ...],
) -> tuple[float, str, float]:
    """Return (error, failure, seconds) of one job, in a worker (:meth:`FoldWorkers.submit`)."""
    fit, model_cls, candidate, set_key, train, held_out, phases, options = job
    t0 = time.perf_counter()
    train = _worker_sets.setdefault(set_key, _resolved(train))
    try:
        error = fit(model_cls, candidate, train, _resolved(held_out), phases,
                    {**options, 'frame_cache': _worker_cache})
        return error, '', time.perf_counter() - t0
    except TPProMPError as e:
        return np.nan, str(e), time.perf_counter() - t0


def _died() -> tuple[float, str, float]:
    """Return the (error, failure, seconds) of a fit whose pool lost a worker, then or before."""
    return (np.nan, "auto: a validation worker process died (out of memory? or a script's own "
            "code outside if __name__ == '__main__':, which every 'spawn' worker runs again); "
            'validate in one process (workers 1), on fewer demos or with smaller n_rbf', 0.0)


class FoldWorkers:
    """
    Worker processes for the fold fits of one validation; a context manager.

    Parameters
    ----------
    workers : int
        Processes, 2 or more.
    demos : sequence of Demo
        The validation's demos, sent to each worker once: a job's demos among them travel as
        their indices.

    """

    def __init__(self, workers: int, demos: Sequence[Demo]) -> None:
        self._index = {id(d): i for i, d in enumerate(demos)}
        self.stopped = _all_stopped.is_set()  # by stop_all
        _open.add(self)
        self._pool = ProcessPoolExecutor(
            workers, mp_context=multiprocessing.get_context('spawn'), initializer=_start_worker,
            initargs=(list(demos),))

    def _refs(self, demos: Sequence[Demo]) -> list[Demo | int]:
        return [self._index.get(id(d), d) for d in demos]

    def __enter__(self) -> 'FoldWorkers':
        return self

    def __exit__(self, *exc: object) -> None:
        _open.discard(self)
        self._pool.shutdown(wait=True, cancel_futures=True)

    def submit(
        self, fit: FoldFit, model_cls: type, candidate: Any, set_key: Hashable,
        train: Sequence[Demo], held_out: Sequence[Demo], phases: np.ndarray,
        options: Mapping[str, Any],
    ) -> Callable[[], tuple[float, str, float]]:
        """
        Start one fold fit; return a call that waits for its (error m or nan, failure, seconds).

        Parameters
        ----------
        fit : callable
            :func:`.auto.fold_fit_error` (a module-level function: the workers import it); its
            TPProMPError becomes the failure, and so does a worker's death (in this fit or an
            earlier one: the pool takes no more).
        model_cls : type
            TPProMP or a subclass.
        candidate : Candidate
            The candidate fit.
        set_key : hashable
            Names the training set: equal keys, equal sets.
        train, held_out : sequence of Demo
            The fold's training set and held-out demos.
        phases : array, shape (Z,)
            Phases of the held-out errors.
        options : dict
            Keyword arguments of the fit, but a frame cache (each worker has its own).

        """
        options = {k: v for k, v in options.items() if k != 'frame_cache'}
        with _taking:
            if self.stopped:
                return _stopped
            try:
                future = self._pool.submit(_worker_fit, (
                    fit, model_cls, candidate, set_key, self._refs(train), self._refs(held_out),
                    phases, options))
            except BrokenProcessPool:  # a worker died in an earlier round
                return _died

        def result() -> tuple[float, str, float]:
            try:
                return future.result()
            except (BrokenProcessPool, CancelledError):
                return _stopped() if self.stopped else _died()

        return result
