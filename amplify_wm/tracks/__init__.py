"""Keypoint tracks: grid, trackers (sim, opencv, cotracker), preprocessing, visualisation."""

from amplify_wm.tracks.classes import classes_to_displacement, classes_to_points, displacement_classes

__all__ = ["classes_to_displacement", "classes_to_points", "displacement_classes"]
