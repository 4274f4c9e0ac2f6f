"""A picture of a motion track: the contact triangle at every state (S3 Fig. 9), the
angles and the translations."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gripsight.errors import SourceError, UsageError
from gripsight.motion.track import TrackRow

__all__ = ["check_plot_path", "plot_track"]

_MATPLOTLIB_MISSING = "matplotlib is not installed: pip install 'gripsight[report]'"


def _supported_types() -> dict[str, str]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as err:
        raise UsageError(_MATPLOTLIB_MISSING) from err
    types: dict[str, str] = FigureCanvasAgg(Figure()).get_supported_filetypes()
    return types


def check_plot_path(path: str | Path) -> None:
    """Refuse a picture path :func:`plot_track` could not write, before any work.

    Raises
    ------
    UsageError
        matplotlib is missing, the path is a folder, or its suffix names no picture type
        matplotlib writes (the message lists those it does).
    """
    target = Path(path)
    types = _supported_types()
    if target.is_dir():
        raise UsageError(f"{target}: is a folder; expected a picture file such as track.png")
    suffix = target.suffix.lower().lstrip(".")
    if suffix not in types:
        known = ", ".join(f".{name}" for name in sorted(types))
        got = f".{suffix}" if suffix else "no suffix"
        raise UsageError(f"{target}: cannot write a picture with {got} (known: {known})")


def plot_track(
    path: str | Path,
    rows: Sequence[TrackRow],
    *,
    points_m: NDArray[np.float64] | None = None,
    poses: Sequence[NDArray[np.float64]] = (),
    title: str = "",
) -> None:
    """Write a picture of the track (PNG, or the type of the path's suffix).

    Parameters
    ----------
    path : path
        See :func:`check_plot_path`.
    rows : sequence of TrackRow
    points_m : ndarray, shape (P, 3), optional
        Points on the object at state 0 (the sensors' contact points); drawn moved by
        each pose as S3 Fig. 9 draws its triangle. Needs ``poses`` (4 x 4 each).
    title : str
    """
    check_plot_path(path)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(12.0, 4.2), dpi=100, layout="constrained")
    figure.get_layout_engine().set(wspace=0.08)  # type: ignore[union-attr, call-arg]
    FigureCanvasAgg(figure)
    states = [r.state for r in rows]
    if points_m is not None and len(poses):
        ax3 = figure.add_subplot(1, 3, 1, projection="3d")
        colours = np.linspace(0.15, 0.85, len(poses))
        for pose, shade in zip(poses, colours, strict=True):
            moved = points_m @ pose[:3, :3].T + pose[:3, 3]
            closed = np.vstack([moved, moved[:1]]) * 1000.0
            ax3.plot(closed[:, 0], closed[:, 1], closed[:, 2], color=(shade, 0.3, 1 - shade))
        ax3.set_xlabel("x (mm)")
        ax3.set_ylabel("y (mm)")
        ax3.set_zlabel("z (mm)", labelpad=-2)
        ax3.set_box_aspect(None, zoom=0.85)
        ax3.set_title("contact points, state 0 (blue) to last (red)", fontsize=9)
        first = 2
    else:
        first = 1
    columns = 3 if first == 2 else 2
    ax = figure.add_subplot(1, columns, first)
    for name in ("rx_deg", "ry_deg", "rz_deg"):
        ax.plot(states, [getattr(r, name) for r in rows], label=name)
    ax.set_xlabel("state")
    ax.set_ylabel("degrees")
    ax.legend(fontsize=8)
    ax.set_title("rotation relative to state 0", fontsize=9)
    ax = figure.add_subplot(1, columns, first + 1)
    for name in ("tx_m", "ty_m", "tz_m"):
        ax.plot(
            states, [1000.0 * getattr(r, name) for r in rows], label=name.replace("_m", " (mm)")
        )
    ax.set_xlabel("state")
    ax.set_ylabel("mm")
    ax.legend(fontsize=8)
    ax.set_title("translation relative to state 0", fontsize=9)
    if title:
        figure.suptitle(title, fontsize=10)
    try:
        figure.savefig(path)
    except OSError as err:
        raise SourceError(f"{path}: cannot write: {err.strerror}") from err
