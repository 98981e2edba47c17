# The video testbed's data: perturbed-expert rollouts of AVDC's 11 tasks, 12 per task, `corner`
# camera: every expert action plus Gaussian noise (std 0.5 in [-1, 1] units, clipped, drawn per
# episode), every rollout kept, cut at 200 simulator steps (50 frames). An episode's motion is so
# not fixed by its instruction and first frame (docs/RESULTS.md, the video testbed). Seed base 5.
#   amplify-wm data metaworld --config configs/data/metaworld_play_avdc.yaml
#   amplify-wm tracks --config configs/tracks/sim_play_avdc.yaml
out_dir: data/metaworld_play_avdc
episodes: 12
seed: 5
keep_failed: true
action_noise: 0.5
max_env_steps: 200
