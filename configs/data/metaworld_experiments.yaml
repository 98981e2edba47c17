# The experiments dataset (world-model, policy and video experiments): AVDC's 11 Meta-World tasks
# x 25 successful scripted-expert demos, from AVDC's three cameras, with the simulator state the
# `sim` tracker needs. Seeds: episode k of task j is attempted with 1 * 100000 + j * 1000 + k
# (seed 1); seed bases 0 (the main job) and 7 (the tracker benchmark) are other datasets, and
# evaluation rollouts draw from base 9 and above, so no evaluation seed is ever a training seed.
#   amplify-wm data metaworld --config configs/data/metaworld_experiments.yaml
#   amplify-wm tracks --config configs/tracks/sim_experiments.yaml
out_dir: data/metaworld_experiments
episodes: 25
seed: 1
cameras: [corner, corner2, corner3]
