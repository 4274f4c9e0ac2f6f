"""Find a dataset's sequences and run them in this process, a process pool or on Dask.

The results do not depend on how the work ran: each sequence is computed by the same
function with the same parameters, and results are ordered by sequence name.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Generator, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

from gripsight.errors import GripsightError, SourceError, UsageError

__all__ = [
    "Skipped","find_sequences", "RunResults", "run_dataset", "run_guarded", "default_workers"]

SEQUENCE_FILE = "sequence.json"

Progress = Callable[[int, int], None]

#: Why the sequences a dead worker process held were not evaluated.
WORKER_DIED = (
    "not evaluated: a worker process died while it held this sequence (killed by the "
    "system, perhaps for memory)"
)
#: When the workers died before any sequence came back: most often a script that
#: starts the run without an ``if __name__ == "__main__":`` guard (each worker runs the
#: script again as it starts, and multiprocessing stops it: its error is printed above).
WORKER_DIED_AT_START = (
    "not evaluated: the worker processes died before any sequence came back (killed by "
    "the system, perhaps for memory, or a script that calls run_dataset with workers > 1 "
    'outside `if __name__ == "__main__":`: each worker imports the script as it starts, '
    "and multiprocessing's error is printed above)"
)


def find_sequences(dataset: str | Path) -> list[tuple[Path, str]]:
    """Every folder below ``dataset`` that holds a ``sequence.json``, with its name.

    The name is the folder's path relative to ``dataset`` (``"."`` when ``dataset`` is
    itself a sequence), sorted.

    Symbolic links to folders are followed (several links to one sequence give several
    names), but a link back to a folder above it, a loop that would repeat that folder's
    sequences under ever longer names, is refused.

    Raises
    ------
    SourceError
        ``dataset`` is not a folder, holds no sequence, or holds a symbolic link loop.
    """
    root = Path(dataset)
    if not root.exists():
        raise SourceError(f"{root}: no such folder")
    if not root.is_dir():
        raise SourceError(f"{root}: expected a dataset folder, got a file")
    found = []
    identity: dict[Path, tuple[int, int]] = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
        here = Path(dirpath)
        status = here.stat()
        identity[here] = (status.st_dev, status.st_ino)
        for above in here.parents:
            if above in identity and identity[above] == identity[here]:
                raise SourceError(
                    f"{here}: a symbolic link loop back to {above}; a dataset's folders "
                    "must not contain themselves"
                )
        dirnames.sort()
        if SEQUENCE_FILE in filenames:
            folder = Path(dirpath)
            found.append((folder, folder.relative_to(root).as_posix()))
    if not found:
        raise SourceError(f"{root}: no sequence found (no {SEQUENCE_FILE} in any folder below)")
    return sorted(found, key=lambda item: item[1])


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class Skipped:
    """A sequence that could not be evaluated, and why."""

    sequence: str
    reason: str


@dataclass
class RunResults:
    """What a dataset run produced; ``interrupted`` when Ctrl-C stopped it early.

    ``runs`` holds what the task's runner returns for each sequence it could run
    (:class:`~gripsight.evaluation.slip.SequenceRun` for slip).
    """

    runs: list[Any] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)
    interrupted: bool = False
    total: int = 0

    @property
    def finished(self) -> int:
        """Sequences done so far, evaluated or skipped."""
        return len(self.runs) + len(self.skipped)

    def add(self, result: Any) -> None:
        """Keep one result."""
        if isinstance(result, Skipped):
            self.skipped.append(result)
        else:
            self.runs.append(result)

    def sort(self) -> None:
        """Order by sequence name."""
        self.runs.sort(key=lambda r: r.sequence)
        self.skipped.sort(key=lambda s: s.sequence)


#: A task's per-sequence function: ``runner(path, name, params, single_thread=...)``,
#: top level and with picklable arguments, returning its run or a ``Skipped``.
SequenceRunner = Callable[..., Any]


def run_dataset(
    sequences: list[tuple[Path, str]],
    params: Any,
    *,
    workers: int | None = None,
    dask_address: str | None = None,
    progress: Progress | None = None,
    runner: SequenceRunner | None = None,
    on_result: Callable[[RunResults], None] | None = None,
) -> RunResults:
    """Run a task (by default the slip detector) over ``sequences``.

    Parameters
    ----------
    sequences : list of (path, name)
        From :func:`find_sequences`.
    params : SlipParams
        The task's parameters (``GraspParams`` for the grasp task).
    workers : int or None
        Local processes; None for :func:`default_workers`; 1 runs in this process.
    dask_address : str or None
        ``tcp://HOST:PORT`` of a running Dask scheduler; its workers need gripsight
        installed. Overrides ``workers``.
    progress : callable or None
        ``progress(done, total)`` after every sequence.
    runner : callable or None
        The per-sequence function: :func:`~gripsight.evaluation.slip.run_sequence` (the
        default, when None), or
        :func:`~gripsight.evaluation.grasp.run_grasp_sequence` for the grasp task.
    on_result : callable or None
        ``on_result(results)`` after every sequence, with the results so far (unsorted).

    Returns
    -------
    RunResults
        A sequence that fails (a ``GripsightError``, ``OSError`` or ``MemoryError`` in
        it, or its worker process dies) is one :class:`Skipped`; the others still count.
        Ctrl-C stops the run at once: what finished is kept, the sequences still running
        are dropped (their worker processes are ended) and ``interrupted`` is set.
    """
    if runner is None:
        from gripsight.evaluation.slip import run_sequence

        runner = run_sequence
    results = RunResults(total=len(sequences))

    def keep(result: Any) -> None:
        results.add(result)
        if progress is not None:
            progress(results.finished, len(sequences))
        if on_result is not None:
            on_result(results)

    n = default_workers() if workers is None else workers
    if dask_address is None and n < 1:
        raise UsageError(f"--workers: expected 1 or more, got {n}")
    try:
        if dask_address is None and (n == 1 or len(sequences) <= 1):
            for path, name in sequences:
                keep(run_guarded(runner, path, name, params))
        else:
            elsewhere = (
                _on_dask(sequences, params, dask_address, runner)
                if dask_address is not None
                else _in_processes(sequences, params, n, runner)
            )
            # closing: a Ctrl-C in keep() ends the workers now, not when collected.
            with closing(elsewhere):
                for result in elsewhere:
                    keep(result)
    except KeyboardInterrupt:
        results.interrupted = True
    results.sort()
    return results


def run_guarded(
    runner: SequenceRunner, path: str | Path, name: str, params: Any, *, single_thread: bool = False
) -> Any:
    """``runner(path, name, params)``, with a failure of this one sequence as a ``Skipped``.

    Top level, so that it runs the same in a worker process or on Dask. Runners return
    ``Skipped`` for data they cannot read; this also catches what escapes them: a
    ``GripsightError`` or ``OSError``, and ``MemoryError`` (a sequence that claims more
    frames than memory holds).
    """
    try:
        return runner(path, name, params, single_thread=single_thread)
    except MemoryError as err:
        return Skipped(name, f"out of memory{f' ({err})' if str(err) else ''}")
    except (GripsightError, OSError) as err:
        return Skipped(name, str(err))


def _in_processes(
    sequences: list[tuple[Path, str]], params: Any, workers: int, runner: SequenceRunner
) -> Generator[Any, None, None]:
    before = {p.pid for p in multiprocessing.active_children()}
    futures: dict[Future[Any], str] = {}
    pool: ProcessPoolExecutor | None = None
    finished = False
    try:
        # The workers start (and import) with Ctrl-C held back; see _ignore_interrupts.
        with _interrupts_held():
            # "spawn": a forked child inherits OpenCV's thread pool in an unknown state and
            # can deadlock in its first parallel call.
            pool = ProcessPoolExecutor(
                max_workers=min(workers, len(sequences)),
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_ignore_interrupts,
            )
            for path, name in sequences:
                job = pool.submit(run_guarded, runner, path, name, params, single_thread=True)
                futures[job] = name
        pending = set(futures)
        came_back = False  # whether a worker has returned a sequence yet
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(done, key=lambda f: futures[f]):
                try:
                    result = future.result()
                except BrokenProcessPool:
                    died = WORKER_DIED if came_back else WORKER_DIED_AT_START
                    yield Skipped(futures[future], died)
                else:
                    came_back = True
                    yield result
        finished = True
    finally:
        if pool is not None:
            for future in futures:
                future.cancel()
            if not finished:
                # Ctrl-C (or an error here): the running sequences are not waited for.
                for process in multiprocessing.active_children():
                    if process.pid not in before:
                        process.terminate()
            pool.shutdown(wait=True, cancel_futures=True)


@contextmanager
def _interrupts_held() -> Iterator[None]:
    """Hold Ctrl-C back for the block, and deliver it when the block ends.

    Processes started in the block inherit SIGINT blocked (see :func:`_ignore_interrupts`).
    This thread blocks it too, and, as another thread of this process may still take the
    signal, Python's handler only notes it meanwhile: a process is never left half
    started (its start-up data half written) by a KeyboardInterrupt.
    """
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    # The first process multiprocessing starts also starts its resource tracker, which
    # unblocks SIGINT in this thread when it is up: start it before blocking.
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    came: list[FrameType | None] = []
    installed = True
    try:
        handler = signal.signal(signal.SIGINT, lambda signum, frame: came.append(frame))
    except ValueError:  # not the main thread: Ctrl-C is not delivered here anyway
        installed = False
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
        if installed:
            signal.signal(signal.SIGINT, signal.default_int_handler if handler is None else handler)
            if came and callable(handler):
                handler(signal.SIGINT, came[0])


def _ignore_interrupts() -> None:
    # Ctrl-C goes to the whole process group: let the parent alone decide to stop (it
    # ends the workers). A worker starts with SIGINT blocked (see _interrupts_held), so
    # one that came while it imported is still pending: ignoring it discards it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _on_dask(
    sequences: list[tuple[Path, str]], params: Any, address: str, runner: SequenceRunner
) -> Generator[Any, None, None]:
    try:
        from distributed import Client, as_completed
    except ImportError as err:
        raise UsageError(
            "--dask needs Dask's distributed scheduler: pip install 'gripsight[dask]'"
        ) from err
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as err:
        raise GripsightError(f"--dask {address}: cannot reach the scheduler: {err}") from err
    try:
        futures = [
            client.submit(
                run_guarded, runner, str(path), name, params, single_thread=True, pure=False
            )
            for path, name in sequences
        ]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()
