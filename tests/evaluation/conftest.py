"""A small labelled dataset written in the sequence format, shared by the tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from gripsight.sinks.sequence import SequenceWriter
from gripsight.synthetic.grasp import GraspScene, SyntheticGraspSource

#: name -> (textured, slip onset or None)
CASES = {
    "textured/slip": (True, 22),
    "textured/still": (True, None),
    "textured/slow": (True, 18),
    "plain/slip": (False, 22),
    "plain/still": (False, None),
}


def write_sequence(folder: Path, scene: GraspScene) -> None:
    source = SyntheticGraspSource(scene)
    info = source.info
    with SequenceWriter(folder, fps=info.fps, intrinsics=info.intrinsics, camera=info.camera,
                        label=info.label, object=info.object) as writer:
        for frame in source:
            writer.write(frame)


def scene_for(textured: bool, onset: int | None, name: str) -> GraspScene:
    return GraspScene(
        width=160, height=120, frames=36, seed=3, object_textured=textured,
        grasp_close_frame=4, lift_start_frame=8, lift_speed_px_per_frame=0.5,
        slip_onset_frame=onset,
        slip_speed_px_per_frame=0.4 if name.endswith("slow") else 1.5,
        slip_frames=10,
    )


@pytest.fixture(scope="session")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("dataset")
    for name, (textured, onset) in CASES.items():
        write_sequence(root / name, scene_for(textured, onset, name))
    return root
