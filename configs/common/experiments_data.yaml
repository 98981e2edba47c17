# The experiments dataset's frames and `sim` tracks, all three cameras, one camera per sample.
data:
  data: data/metaworld_experiments
  tracks: data/tracks/sim_experiments
  views: [corner, corner2, corner3]
  view_samples: true
