# CoTracker, as in the paper: needs the cotracker package and a local checkpoint.
out_dir: data/tracks/cotracker
tracker: cotracker
cotracker: {checkpoint: checkpoints/scaled_offline.pth, device: cuda}
