# Ground-truth `sim` tracks of the video testbed's play data (configs/data/metaworld_play_avdc.yaml).
data: data/metaworld_play_avdc
out_dir: data/tracks/sim_play_avdc
