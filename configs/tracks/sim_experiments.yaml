# Ground-truth `sim` tracks of every camera of the experiments dataset.
data: data/metaworld_experiments
out_dir: data/tracks/sim_experiments
