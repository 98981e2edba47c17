# The many-task dataset: every Meta-World v3 task x 20 demos, otherwise as the experiments dataset.
# A task whose expert cannot reach 20 successes in 60 tries is skipped (expert_failed/<task>.json;
# generation_report.json lists every task's expert success). Seed base 2.
#   amplify-wm data metaworld --config configs/data/metaworld_all.yaml
#   amplify-wm tracks --config configs/tracks/sim_all.yaml
base: metaworld_experiments.yaml
out_dir: data/metaworld_all
tasks: [assembly, basketball, bin-picking, box-close, button-press, button-press-topdown, button-press-topdown-wall,
        button-press-wall, coffee-button, coffee-pull, coffee-push, dial-turn, disassemble, door-close, door-lock,
        door-open, door-unlock, drawer-close, drawer-open, faucet-close, faucet-open, hammer, hand-insert,
        handle-press, handle-press-side, handle-pull, handle-pull-side, lever-pull, peg-insert-side, peg-unplug-side,
        pick-out-of-hole, pick-place, pick-place-wall, plate-slide, plate-slide-back, plate-slide-back-side,
        plate-slide-side, push, push-back, push-wall, reach, reach-wall, shelf-place, soccer, stick-pull, stick-push,
        sweep, sweep-into, window-close, window-open]
episodes: 20
seed: 2
expert_failures: skip
