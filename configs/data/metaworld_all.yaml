# The many-task dataset (issue 20): every Meta-World v3 task (50) x 20 successful scripted-expert
# demos, from AVDC's three cameras, with the simulator state the `sim` tracker needs; otherwise as
# the experiments dataset. A task whose expert cannot reach 20 successes in 60 tries gets no file
# (expert_failures: skip; its tally is in expert_failed/<task>.json), and generation_report.json
# lists every task's expert success, the skipped ones under "expert_failed". Seeds: episode k of task j (in the list below) is attempted with
# 2 * 100000 + j * 1000 + k (seed 2): no other dataset's seeds, and no evaluation seed (bases >= 9).
#   amplify-wm data metaworld --config configs/data/metaworld_all.yaml
#   amplify-wm tracks --config configs/tracks/sim_all.yaml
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
cameras: [corner, corner2, corner3]
image_size: [128, 128]
frame_stride: 4
expert_failures: skip
