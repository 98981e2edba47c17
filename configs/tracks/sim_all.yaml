# Ground-truth `sim` tracks of every camera of the many-task dataset (configs/data/metaworld_all.yaml).
data: data/metaworld_all
out_dir: data/tracks/sim_all
