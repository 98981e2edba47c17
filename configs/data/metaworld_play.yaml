# "Play" data (issue 20, item 2): perturbed-expert rollouts of the 39 training tasks of
# configs/experiments/zero_shot_many_cpu.yaml, 10 per task: every expert action plus Gaussian noise of
# standard deviation 0.5 (in the action space's [-1, 1] units, clipped), seeded per episode; the
# recorded action is the one executed. Every rollout is kept, whether it succeeded or not
# (keep_failed), so these are interactions, not demonstrations; each is cut at 200 simulator steps
# (50 frames; a demo takes about 25). Ten rollouts of at most 50 frames per task is the frame budget of the
# 20 demos of about 25 frames that the demo-trained runs see, so play and demos are compared at about
# equal data. Cameras and sim state as the many-task dataset.
# Seeds: base 3 (no other dataset's, no evaluation seed).
#   amplify-wm data metaworld --config configs/data/metaworld_play.yaml
#   amplify-wm tracks --config configs/tracks/sim_play.yaml
out_dir: data/metaworld_play
tasks: [door-lock, plate-slide-back-side, button-press, pick-place, pick-out-of-hole, box-close, soccer,
        handle-press, basketball, disassemble, peg-insert-side, handle-pull-side, plate-slide, plate-slide-side,
        push-wall, sweep, sweep-into, hand-insert, assembly, lever-pull, stick-pull, dial-turn, button-press-wall,
        reach-wall, pick-place-wall, handle-press-side, stick-push, coffee-push, hammer, door-unlock, door-open,
        coffee-button, window-open, button-press-topdown-wall, drawer-close, push, shelf-place, faucet-close, reach]
episodes: 10
seed: 3
keep_failed: true
action_noise: 0.5
cameras: [corner, corner2, corner3]
image_size: [128, 128]
frame_stride: 4
max_env_steps: 200
