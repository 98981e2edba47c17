# Ground-truth tracks from the simulator state recorded with the demos (the defaults).
out_dir: data/tracks/sim
