"""Start-up time of the command line against ``python -c "import numpy, cv2"``.

Every command parses its options before it imports the detectors it runs, so ``--help``
costs about what importing numpy and OpenCV does. Prints the median of ``--runs`` runs of
each and the ratio to the baseline, measured in this run.

    python benchmarks/startup.py [--runs 7]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

COMMANDS = {
    "python -c 'import numpy, cv2' (baseline)": ["-c", "import numpy, cv2"],
    "gripsight --help": ["-m", "gripsight", "--help"],
    "gripsight slip --help": ["-m", "gripsight", "slip", "--help"],
    "gripsight evaluate --help": ["-m", "gripsight", "evaluate", "--help"],
    "gripsight tune --help": ["-m", "gripsight", "tune", "--help"],
    "gripsight config show": ["-m", "gripsight", "config", "show"],
}


#: Bytecode is written and read as on an installed copy: with PYTHONDONTWRITEBYTECODE set,
#: every run would compile gripsight's modules from source again.
_ENV = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}


def _seconds(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, *args], check=True, stdout=subprocess.DEVNULL, env=_ENV)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="runs of each (default 7)")
    runs = parser.parse_args().runs
    medians: dict[str, float] = {}
    for name, args in COMMANDS.items():
        _seconds(args)  # warm the file cache and write the bytecode
        medians[name] = statistics.median(_seconds(args) for _ in range(runs))
    base = next(iter(medians.values()))
    print(f"{'command':<44} {'median s':>9} {'x baseline':>11}")
    for name, seconds in medians.items():
        print(f"{name:<44} {seconds:9.3f} {seconds / base:11.2f}")


if __name__ == "__main__":
    main()
