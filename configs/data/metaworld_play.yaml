# "Play" data: metaworld_play_avdc.yaml's perturbed-expert rollouts (interactions, not demos) of
# the 39 training tasks of configs/experiments/zero_shot_many_cpu.yaml, 10 per task, 3 cameras:
# about the frame budget of the 20 demos per task the demo-trained runs see. Seed base 3.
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
