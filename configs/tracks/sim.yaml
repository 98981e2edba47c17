# Ground-truth tracks from the simulator state recorded with the demos.
source: metaworld
data: data/metaworld
out_dir: data/tracks/sim
tracker: sim
