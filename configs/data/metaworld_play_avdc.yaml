# The video testbed's data: perturbed-expert rollouts of AVDC's eleven Meta-World tasks, 12 per
# task, `corner` camera. Every expert action gets Gaussian noise of standard deviation 0.5 (in the
# action space's [-1, 1] units, clipped), seeded per episode, and every rollout is kept
# (keep_failed), cut at 200 simulator steps (50 frames). The noise is drawn per episode, so an
# episode's motion is not fixed by its instruction and first frame: what the true motion tokens
# tell a video model, the text and the frame cannot (docs/RESULTS.md, the video testbed).
# Seeds: base 5 (no other dataset's, no evaluation seed).
#   amplify-wm data metaworld --config configs/data/metaworld_play_avdc.yaml
#   amplify-wm tracks --config configs/tracks/sim_play_avdc.yaml
out_dir: data/metaworld_play_avdc
episodes: 12
seed: 5
keep_failed: true
action_noise: 0.5
max_env_steps: 200
