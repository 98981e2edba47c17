"""Keypoint tracks: grid, trackers (sim, opencv, cotracker), preprocessing, visualisation."""
