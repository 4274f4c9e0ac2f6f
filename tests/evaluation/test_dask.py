"""The dataset run on a real Dask scheduler with two workers, started here on loopback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from gripsight.config import SlipParams
from gripsight.evaluation.execute import find_sequences, run_dataset
from tests.optional import require

require("distributed")


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    folder = tmp_path_factory.mktemp("dask")
    info = folder / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs = [subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", "0", "--no-dashboard", "--scheduler-file", str(info)],
        cwd=folder, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )]
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(info.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "2",
             "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1",
             "--local-directory", str(folder)],
            cwd=folder, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        ))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=120)
            assert len(client.scheduler_info()["workers"]) == 2
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def test_dask_gives_the_same_numbers_as_the_local_run(dataset: Path, scheduler: str) -> None:
    sequences = find_sequences(dataset)
    local = run_dataset(sequences, SlipParams(), workers=1)
    remote = run_dataset(sequences, SlipParams(), dask_address=scheduler)
    assert not remote.interrupted and remote.skipped == []
    assert [r.sequence for r in remote.runs] == [r.sequence for r in local.runs]
    for a, b in zip(local.runs, remote.runs, strict=True):
        assert np.array_equal(a.scores_px, b.scores_px, equal_nan=True), a.sequence
        assert a.grasp_start_frame == b.grasp_start_frame


def test_cli_on_dask_prints_the_local_table(dataset: Path, scheduler: str, tmp_path: Path
                                            ) -> None:
    def evaluate(*extra: str) -> dict[str, object]:
        out = tmp_path / f"{len(extra)}.json"
        result = subprocess.run(
            [sys.executable, "-m", "gripsight", "evaluate", str(dataset), "--json", str(out),
             *extra], capture_output=True, text=True, timeout=300,
        )
        assert result.returncode == 0, result.stderr
        data = json.loads(out.read_text())
        assert isinstance(data, dict)
        return data

    local = evaluate("--workers", "1")
    remote = evaluate("--dask", scheduler)
    for key in ("overall", "textured", "untextured", "per_sequence", "delay_frames", "frames"):
        assert remote[key] == local[key], key
