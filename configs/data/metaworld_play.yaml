# "Play" data: the video testbed's perturbed-expert rollouts (metaworld_play_avdc.yaml: noise 0.5,
# every rollout kept, interactions rather than demonstrations, 200 simulator steps = 50 frames) of
# the 39 training tasks of configs/experiments/zero_shot_many_cpu.yaml, 10 per task, from the
# many-task dataset's three cameras. Ten rollouts of at most 50 frames per task is the frame budget
# of the 20 demos of about 25 frames that the demo-trained runs see, so play and demos are compared
# at about equal data. Seeds: base 3 (no other dataset's, no evaluation seed).
#   amplify-wm data metaworld --config configs/data/metaworld_play.yaml
#   amplify-wm tracks --config configs/tracks/sim_play.yaml
base: metaworld_play_avdc.yaml
out_dir: data/metaworld_play
tasks: [door-lock, plate-slide-back-side, button-press, pick-place, pick-out-of-hole, box-close, soccer,
        handle-press, basketball, disassemble, peg-insert-side, handle-pull-side, plate-slide, plate-slide-side,
        push-wall, sweep, sweep-into, hand-insert, assembly, lever-pull, stick-pull, dial-turn, button-press-wall,
        reach-wall, pick-place-wall, handle-press-side, stick-push, coffee-push, hammer, door-unlock, door-open,
        coffee-button, window-open, button-press-topdown-wall, drawer-close, push, shelf-place, faucet-close, reach]
episodes: 10
seed: 3
cameras: [corner, corner2, corner3]
