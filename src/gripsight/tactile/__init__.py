"""S1: motion of what presses on an optical tactile skin, from its marker array.

Preprocessing (``preprocess``), Lucas-Kanade corners (``lk``), blob markers (``blob``),
mean brightness and the streaming :class:`TactileTracker` (``tracker``), and a
sequence-level slip decision from the marker field (``slip``).
"""

from gripsight.tactile.blob import BlobTracker, MarkerMatches, detect_markers, marker_polarity
from gripsight.tactile.lk import LKTracker, PointTracks, detect_corners, track_points
from gripsight.tactile.preprocess import preprocess_tactile, region_mask, to_grey
from gripsight.tactile.tracker import TactileAnalysis, TactileTracker, mean_brightness

__all__ = [
    "BlobTracker",
    "MarkerMatches",
    "detect_markers",
    "marker_polarity",
    "LKTracker",
    "PointTracks",
    "detect_corners",
    "track_points",
    "preprocess_tactile",
    "region_mask",
    "to_grey",
    "TactileAnalysis",
    "TactileTracker",
    "mean_brightness",
]
