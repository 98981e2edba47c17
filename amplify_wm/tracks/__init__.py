"""Keypoint tracks: grid, trackers (sim, opencv, cotracker), preprocessing, visualisation."""

from amplify_wm.tracks.classes import (
    DECODINGS,
    classes_to_displacement,
    classes_to_points,
    displacement_classes,
    logits_to_points,
)

__all__ = [
    "DECODINGS",
    "classes_to_displacement",
    "classes_to_points",
    "displacement_classes",
    "logits_to_points",
]
