"""The long-running commands under Ctrl-C, a sequence that cannot fit in memory, and
options that make no sense.

Ctrl-C is a real SIGINT. To send it at a chosen point of a process's start (while it
imports), a ``sitecustomize`` put on the child's ``PYTHONPATH`` watches imports and
signals its own process when a named module is about to be imported.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from gripsight.config import SlipParams
from gripsight.evaluation.execute import find_sequences, run_dataset
from gripsight.evaluation.slip import SequenceRun, Skipped

from ..evaluation.conftest import scene_for, write_sequence
from ..evaluation.test_slip_evaluation import start_evaluate, wait_for_json, write_endless_sequence

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")

SRC = Path(__file__).resolve().parents[2] / "src"

#: Imported by every Python process whose PYTHONPATH has its folder first.
SITECUSTOMIZE = '''
import os, signal, sys

class _SignalOnImport:
    """SIGINT to this process when GRIPSIGHT_TEST_SIGINT_AT is about to be imported, in
    the main process or in a worker (GRIPSIGHT_TEST_SIGINT_IN = main | worker)."""

    def __init__(self):
        self.at = os.environ.get("GRIPSIGHT_TEST_SIGINT_AT")
        self.where = os.environ.get("GRIPSIGHT_TEST_SIGINT_IN", "main")
        self.fired = False

    def find_spec(self, fullname, path=None, target=None):
        if self.fired or fullname != self.at:
            return None
        mp = sys.modules.get("multiprocessing")
        worker = mp is not None and mp.current_process().name != "MainProcess"
        if worker == (self.where == "worker"):
            self.fired = True
            os.kill(os.getpid(), signal.SIGINT)
        return None

sys.meta_path.insert(0, _SignalOnImport())
'''

#: What the ``gripsight`` console script that pip writes runs.
CONSOLE_SCRIPT = "import sys\nfrom gripsight.cli.main import main\nsys.exit(main())\n"


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two short textured sequences: one that slips, one that does not."""
    root = tmp_path_factory.mktemp("small")
    write_sequence(root / "a", scene_for(True, 22, "a"))
    write_sequence(root / "b", scene_for(True, None, "b"))
    return root


@pytest.fixture(scope="module")
def endless(small: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("endless") / "sequence"
    write_endless_sequence(folder, small / "a")
    return folder


def gripsight(*args: str | Path, env: dict[str, str] | None = None,
              console_script: bool = False) -> subprocess.CompletedProcess[str]:
    entry = ["-c", CONSOLE_SCRIPT] if console_script else ["-m", "gripsight"]
    return subprocess.run([sys.executable, *entry, *map(str, args)], capture_output=True,
                          text=True, timeout=600, env=env)


def signalling_env(tmp_path: Path, module: str, where: str = "main") -> dict[str, str]:
    hook = tmp_path / "hook"
    hook.mkdir(exist_ok=True)
    (hook / "sitecustomize.py").write_text(SITECUSTOMIZE)
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(hook), str(SRC)]),
            "GRIPSIGHT_TEST_SIGINT_AT": module, "GRIPSIGHT_TEST_SIGINT_IN": where}


# ------------------------------------------------------------------ Ctrl-C at start-up


@pytest.mark.parametrize("console_script", [False, True], ids=["python-m", "console-script"])
@pytest.mark.parametrize("module", [
    "gripsight.cli.evaluate",  # while gripsight.cli.main imports its commands
    "gripsight.ros2.node",  # while main() builds the parser
])
def test_ctrl_c_while_starting_is_one_line_and_130(small: Path, tmp_path: Path, module: str,
                                                   console_script: bool) -> None:
    result = gripsight("evaluate", small, "--workers", "1",
                       env=signalling_env(tmp_path, module), console_script=console_script)
    assert result.returncode == 130, result.stderr
    assert result.stderr == "gripsight: interrupted\n"
    assert result.stdout == ""


def test_ctrl_c_while_a_worker_imports_is_ignored_there(small: Path, tmp_path: Path) -> None:
    # The Ctrl-C reaches a worker only (as if the parent had missed it): the worker drops
    # it, without a traceback, and the run goes on.
    out = tmp_path / "e.json"
    env = signalling_env(tmp_path, "gripsight.evaluation.execute", where="worker")
    result = gripsight("evaluate", small, "--workers", "2", "--json", out, env=env)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr and "KeyboardInterrupt" not in result.stderr
    summary = json.loads(out.read_text())
    assert summary["sequences"] == 2 and summary["interrupted"] is False
    assert summary["sequences_finished"] == summary["sequences_total"] == 2


# ------------------------------------------------------- Ctrl-C while sequences run


@pytest.mark.parametrize("workers", ["1", "2"])
def test_ctrl_c_before_any_sequence_finished_is_130(endless: Path, tmp_path: Path,
                                                    workers: str) -> None:
    data = tmp_path / "data"
    data.mkdir()
    os.symlink(endless, data / "x")
    os.symlink(endless, data / "y")
    out = tmp_path / "e.json"
    proc = start_evaluate(data, out, workers)
    started = wait_for_json(out, proc, 0)
    assert started["sequences_total"] == 2 and started["sequences"] == 0
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr == "gripsight: interrupted\n"
    summary = json.loads(out.read_text())
    assert summary["interrupted"] is True
    assert summary["sequences_finished"] == 0 and summary["sequences_total"] == 2


def test_one_sequence_out_of_memory_is_skipped_alone(small: Path, tmp_path: Path) -> None:
    resource = pytest.importorskip("resource")
    data = tmp_path / "data"
    shutil.copytree(small, data)
    huge = data / "huge"
    shutil.copytree(small / "a", huge)
    document = json.loads((huge / "sequence.json").read_text())
    document["frames"] = 10**8
    (huge / "sequence.json").write_text(json.dumps(document))
    limit = 2 * 1024**3

    def limit_memory() -> None:  # address space: numpy, OpenCV and SciPy fit, 10^8 frames not
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "MALLOC_ARENA_MAX": "2"}
    # In worker processes (in this one, the same guard is run by the test below).
    out = tmp_path / "e.json"
    result = subprocess.run(
        [sys.executable, "-m", "gripsight", "evaluate", str(data), "--workers", "2",
         "--json", str(out)], capture_output=True, text=True, timeout=600, env=env,
        preexec_fn=limit_memory,
    )
    assert result.returncode == 0, result.stderr
    assert "skipped        huge: " in result.stdout
    summary = json.loads(out.read_text())
    assert [s["sequence"] for s in summary["skipped"]] == ["huge"]
    assert [p["sequence"] for p in summary["per_sequence"]] == ["a", "b"]
    assert summary["sequences_finished"] == summary["sequences_total"] == 3


def test_memory_error_in_one_sequence_keeps_the_others(small: Path) -> None:
    sequences = find_sequences(small)
    results = run_dataset(sequences, SlipParams(), workers=1, runner=_fails_on_b)
    assert [r.sequence for r in results.runs] == ["a"]
    assert results.skipped == [Skipped("b", "out of memory (frame buffer)")]


def _fails_on_b(path: Path, name: str, params: SlipParams, *,
                single_thread: bool = False) -> SequenceRun | Skipped:
    from gripsight.evaluation.slip import run_sequence

    if name == "b":
        raise MemoryError("frame buffer")
    return run_sequence(path, name, params, single_thread=single_thread)



#: A script that runs two sequences in two worker processes, with or without the
#: ``__main__`` guard that multiprocessing's "spawn" start needs.
SCRIPT = """
import sys
from pathlib import Path
from gripsight.config import SlipParams
from gripsight.evaluation.execute import find_sequences, run_dataset

def run():
    results = run_dataset(find_sequences(Path(sys.argv[1])), SlipParams(), workers=2)
    for skipped in results.skipped:
        print("SKIPPED", skipped.sequence, skipped.reason)
    print("RUNS", [r.sequence for r in results.runs])
"""


@pytest.mark.parametrize("guarded", [True, False])
def test_a_script_without_the_main_guard_is_told_so(
    small: Path, tmp_path: Path, guarded: bool
) -> None:
    script = tmp_path / "run.py"
    call = 'if __name__ == "__main__":\n    run()\n' if guarded else "run()\n"
    script.write_text(SCRIPT + call)
    result = subprocess.run(
        [sys.executable, str(script), str(small)], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr
    if guarded:
        assert "RUNS ['a', 'b']" in result.stdout
        assert "SKIPPED" not in result.stdout
    else:  # every worker stops as it starts: each sequence says why it may be
        skipped = [line for line in result.stdout.splitlines() if line.startswith("SKIPPED")]
        assert [line.split()[1] for line in skipped] == ["a", "b"]
        assert all('`if __name__ == "__main__":`' in line for line in skipped)
        assert "RUNS []" in result.stdout


# ------------------------------------------------------------------ options


def run_main(capsys: pytest.CaptureFixture[str], *args: str | Path) -> tuple[int, str]:
    """The command's exit status and stderr (its ``main``, in this process)."""
    from gripsight.cli.main import main

    status = main([str(a) for a in args])
    return status, capsys.readouterr().err


@pytest.mark.parametrize("options, problem", [
    (["--trials", "-1"], "--trials: expected 1 or more, got -1"),
    (["--trials", "0"], "--trials: expected 1 or more, got 0"),
    (["--workers", "0"], "--workers: expected 1 or more, got 0"),
    (["--seed", "-2"], "--seed: expected 0 or more, got -2"),
    (["--size", "0x0"], "--size: expected at least 64x48, got 0x0"),
    (["--size", "640"], "--size: expected WIDTHxHEIGHT such as 640x480, got '640'"),
    (["--fps", "0"], "--fps: expected a number > 0, got 0.0"),
    (["--fps", "nan"], "--fps: expected a number > 0, got nan"),
    (["--duration-s", "-1"], "--duration-s: expected >= 2.0 (close, lift and hold), got -1.0"),
    (["--duration-s", "inf"], "--duration-s: expected a finite number, got inf"),
])
def test_simulate_option_mistakes_exit_2_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str], problem: str
) -> None:
    out = tmp_path / "sim"
    status, err = run_main(capsys, "simulate", out, "--quiet", *options)
    assert status == 2, err
    assert err == f"gripsight: error: {problem}\n"
    assert not out.exists()  # nothing written


def test_simulate_into_a_folder_with_files_needs_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sim"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    status, err = run_main(capsys, "simulate", out, "--quiet", "--trials", "1")
    assert status == 2, err
    assert err.count("\n") == 1
    assert err.startswith(f"gripsight: error: {out}: expected an empty or missing folder")
    assert "--overwrite" in err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    file = tmp_path / "file"
    file.write_text("x")
    status, err = run_main(capsys, "simulate", file, "--quiet")
    assert status == 2
    assert err == f"gripsight: error: {file}: expected a folder for the dataset, got a file\n"


@pytest.mark.parametrize("command", [
    ["evaluate", "--workers", "0"],
    ["evaluate", "--workers", "-3", "--task", "grasp"],
    ["evaluate", "--workers", "0", "--task", "tactile"],
    ["tune", "--trials", "2", "--workers", "0"],
])
def test_evaluate_and_tune_workers_below_1_exit_2_before_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: list[str]
) -> None:
    # The dataset does not exist: the option is reported first, as a usage mistake.
    status, err = run_main(capsys, command[0], tmp_path / "missing", *command[1:])
    workers = command[command.index("--workers") + 1]
    assert status == 2, err
    assert err == f"gripsight: error: --workers: expected 1 or more, got {workers}\n"


@pytest.mark.parametrize("options, problem", [
    (["--trials", "-1"], "--trials: expected 1 or more, got -1"),
    (["--trials", "2", "--seed", "-1"], "--seed: expected 0 or more, got -1"),
])
def test_tune_option_mistakes_exit_2_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], options: list[str], problem: str
) -> None:
    status, err = run_main(capsys, "tune", tmp_path / "missing", *options)
    assert status == 2, err
    assert err == f"gripsight: error: {problem}\n"
