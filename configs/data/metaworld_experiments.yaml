# The experiments dataset: AVDC's 11 Meta-World tasks x 25 successful scripted-expert demos, 3
# cameras, with the simulator state the `sim` tracker needs. Episode k of task j is attempted with
# seed 1 * 100000 + j * 1000 + k; bases 0 (main job), 2, 3, 5 and 7 are other datasets, and
# evaluation draws from 9 up, so no evaluation seed is ever a training seed.
#   amplify-wm data metaworld --config configs/data/metaworld_experiments.yaml
#   amplify-wm tracks --config configs/tracks/sim_experiments.yaml
out_dir: data/metaworld_experiments
episodes: 25
seed: 1
cameras: [corner, corner2, corner3]
