# Ground-truth `sim` tracks of every camera of the play dataset (configs/data/metaworld_play.yaml).
data: data/metaworld_play
out_dir: data/tracks/sim_play
