# Ground-truth `sim` tracks of every camera of the play dataset (configs/data/metaworld_play.yaml).
source: metaworld
data: data/metaworld_play
out_dir: data/tracks/sim_play
tracker: sim
