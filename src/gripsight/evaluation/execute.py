"""Find a dataset's sequences and run them in this process, a process pool or on Dask.

The results do not depend on how the work ran: each sequence is computed by the same
function with the same parameters, and results are ordered by sequence name.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gripsight.errors import GripsightError, SourceError, UsageError
from gripsight.evaluation.slip import Skipped, run_sequence

__all__ = ["find_sequences", "RunResults", "run_dataset", "default_workers"]

SEQUENCE_FILE = "sequence.json"

Progress = Callable[[int, int], None]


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
    runner: SequenceRunner = run_sequence,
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
    runner : callable
        The per-sequence function: :func:`~gripsight.evaluation.slip.run_sequence`, or
        :func:`~gripsight.evaluation.grasp.run_grasp_sequence` for the grasp task.

    Returns
    -------
    RunResults
        Ctrl-C stops the run: what finished is kept and ``interrupted`` is set.
    """
    results = RunResults(total=len(sequences))
    done = 0

    def keep(result: Any) -> None:
        nonlocal done
        results.add(result)
        done += 1
        if progress is not None:
            progress(done, len(sequences))

    try:
        if dask_address is not None:
            for result in _on_dask(sequences, params, dask_address, runner):
                keep(result)
        else:
            n = default_workers() if workers is None else workers
            if n < 1:
                raise UsageError(f"--workers: expected 1 or more, got {n}")
            if n == 1 or len(sequences) == 1:
                for path, name in sequences:
                    keep(runner(path, name, params))
            else:
                for result in _in_processes(sequences, params, n, runner):
                    keep(result)
    except KeyboardInterrupt:
        results.interrupted = True
    results.sort()
    return results


def _in_processes(
    sequences: list[tuple[Path, str]], params: Any, workers: int, runner: SequenceRunner
) -> Iterator[Any]:
    # "spawn": a forked child inherits OpenCV's thread pool in an unknown state and can
    # deadlock in its first parallel call.
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(sequences)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_ignore_interrupts,
    )
    futures: set[Future[Any]] = {
        pool.submit(runner, path, name, params, single_thread=True)
        for path, name in sequences
    }
    try:
        while futures:
            finished, futures = wait(futures, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
    finally:
        for future in futures:
            future.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _ignore_interrupts() -> None:
    # Ctrl-C goes to the whole process group: let the parent alone decide to stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _on_dask(
    sequences: list[tuple[Path, str]], params: Any, address: str, runner: SequenceRunner
) -> Iterator[Any]:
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
            client.submit(runner, str(path), name, params, single_thread=True, pure=False)
            for path, name in sequences
        ]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()
