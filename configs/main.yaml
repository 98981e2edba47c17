# The main job (README): 11 AVDC Meta-World tasks x 3 expert demos, `corner` camera,
# ground-truth `sim` tracks and `opencv` tracks, the tracker report and a GIF.
data:
  out_dir: runs/main/data/metaworld
  episodes: 3
tracks:
  data: runs/main/data/metaworld
  out_dir: runs/main/tracks
trackers: [sim, opencv]
report: runs/main/tracker_report.json
gif: runs/main/tracks.gif
