# Ground-truth tracks from the simulator state recorded with the demos (the defaults).
data: data/metaworld
out_dir: data/tracks/sim
