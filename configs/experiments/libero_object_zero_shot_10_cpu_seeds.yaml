# LIBERO-Object zero-shot on the paper's protocol, replicated over training seeds (issue 19, item 6):
# exactly libero_object_zero_shot_10_cpu.yaml's split, world model, training and evaluation (the
# 3 held-out tasks x init states 0-9, 30 rollouts per policy), with training seeds 0 and 1 for
# AMPLIFY's inverse model and for BC. Seed 0 is libero_object_zero_shot_10_cpu.yaml's run (the same
# stage in the same stages_dir, so it is reused where it was trained). The table adds each method's
# mean and standard deviation over its runs, and their difference against that spread.
#   amplify-wm experiment policy --config configs/experiments/libero_object_zero_shot_10_cpu_seeds.yaml
# Its rows can run as separate processes into one out_dir (`--only '["amplify_s1"]'` beside
# `--only '["bc_s1"]'`), as the single-seed preset's.
name: libero_object_zero_shot_10_cpu_seeds
description: "LIBERO-Object zero-shot, the paper's protocol, over 2 training seeds: forward model on the videos of all 10 tasks; inverse models on the actions of 7; evaluated on the 3 held-out tasks x init states 0-9."
tokenizer: runs/tokenizer/libero_object
split:
  train_tasks: [pick_up_the_alphabet_soup_and_place_it_in_the_basket, pick_up_the_cream_cheese_and_place_it_in_the_basket,
                pick_up_the_salad_dressing_and_place_it_in_the_basket, pick_up_the_bbq_sauce_and_place_it_in_the_basket,
                pick_up_the_tomato_sauce_and_place_it_in_the_basket, pick_up_the_milk_and_place_it_in_the_basket,
                pick_up_the_chocolate_pudding_and_place_it_in_the_basket]
  held_out_tasks: [pick_up_the_ketchup_and_place_it_in_the_basket, pick_up_the_butter_and_place_it_in_the_basket,
                   pick_up_the_orange_juice_and_place_it_in_the_basket]
forwards:
  - {name: all_videos, path: runs/forward/libero_object}
runs:
  - {name: amplify_s0, method: AMPLIFY, x: held-out tasks, forward: all_videos, inverse: configs/inverse/libero_object.yaml,
     overrides: {train.progress: false, train.seed: 0}}
  - {name: bc_s0, method: BC, x: held-out tasks, inverse: configs/inverse/libero_object_bc.yaml,
     overrides: {train.progress: false, train.seed: 0}}
  - {name: amplify_s1, method: AMPLIFY, x: held-out tasks, forward: all_videos, inverse: configs/inverse/libero_object.yaml,
     overrides: {train.progress: false, train.seed: 1}}
  - {name: bc_s1, method: BC, x: held-out tasks, inverse: configs/inverse/libero_object_bc.yaml,
     overrides: {train.progress: false, train.seed: 1}}
eval: configs/eval/libero.yaml
eval_overrides: {libero: {suite: libero_object, episodes: 10}, num_workers: 1, progress: false}
x_label: split
stages_dir: runs/experiments/stages_libero_zs
out_dir: runs/experiments/libero_object_zero_shot_10_cpu_seeds
