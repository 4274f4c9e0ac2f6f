"""`gripsight motion --rgbd`: a recorded RGB-D sequence with a known motion, end to end."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gripsight.sinks.sequence import SequenceWriter
from gripsight.synthetic.rigid import (
    RigidScene,
    SyntheticRigidSource,
    object2camera_from,
    rigid_motion_poses,
)


def test_rgbd_track_of_a_recorded_sequence(tmp_path: Path) -> None:
    scene = RigidScene()
    start = object2camera_from((0.0, 0.0, 0.30), (12.0, -10.0, 5.0))
    poses = rigid_motion_poses(start, frames=10, rotation_deg_per_frame=(0.0, 0.8, 0.0),
                               translation_m_per_frame=(0.002, 0.0, 0.001))
    source = SyntheticRigidSource(scene, poses)
    # 0.1 mm depth units, so that the file keeps the renderer's depth
    with SequenceWriter(tmp_path / "seq", fps=scene.fps, intrinsics=scene.intrinsics,
                        depth_scale=0.0001) as writer:
        for frame in source:
            writer.write(frame)
    result = subprocess.run(
        [sys.executable, "-m", "gripsight", "motion", "--rgbd", str(tmp_path / "seq"), "--out",
         str(tmp_path / "track.csv"), "--quiet"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    header, *rows = (tmp_path / "track.csv").read_text().splitlines()
    assert header == "state,rx_deg,ry_deg,rz_deg,tx_m,ty_m,tz_m,residual_m"
    assert len(rows) == 10
    last = np.array([float(v) for v in rows[-1].split(",")])
    truth = poses[-1] @ np.linalg.inv(poses[0])  # the object's motion in the camera frame
    angles = Rotation.from_matrix(truth[:3, :3]).as_euler("xyz", degrees=True)
    assert last[1:4] == pytest.approx(angles, abs=0.2)
    assert last[4:7] == pytest.approx(truth[:3, 3], abs=0.002)
    assert "frames not judged 0" in result.stdout
    without = subprocess.run(
        [sys.executable, "-m", "gripsight", "motion", "--rgbd", str(tmp_path / "seq"),
         "--geometry", "x.toml"], capture_output=True, text=True, timeout=60,
    )
    assert without.returncode == 2
