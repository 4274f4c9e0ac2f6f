"""The ``NAME=DIR`` arguments of the head-camera benchmarks (``grasp_worlds.py``,
``watch_slip.py``): each a ``gripsight simulate DIR --camera head`` dataset."""

from __future__ import annotations

import argparse
from pathlib import Path


def head_sets(parser: argparse.ArgumentParser, items: list[str]) -> list[tuple[str, list[Path]]]:
    """Each item's name (its folder when none is given) and head trial folders, in order.

    A folder without ``head/trial-*`` is refused through ``parser.error`` (one line, exit
    status 2) before anything is run.
    """
    sets = []
    for item in items:
        name, _, folder = item.rpartition("=")
        trials = sorted((Path(folder) / "head").glob("trial-*"))
        if not trials:
            parser.error(f"{folder}: no head/trial-* folders (a gripsight simulate "
                         "--camera head dataset?)")
        sets.append((name or folder, trials))
    return sets
