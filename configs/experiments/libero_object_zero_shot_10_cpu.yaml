# LIBERO-Object zero-shot on the paper's evaluation protocol (issue 19, item 6): the runs, split and
# stages of libero_object_zero_shot_cpu.yaml (the forward model on the videos of all 10 tasks, the
# inverse models on the actions of 7, shared through stages_dir), evaluated on the 3 held-out tasks
# from the first 10 init states of each, the paper's 10 rollouts per task (30 per policy).
# Paper's: 500 control steps, init states 0-9, success = the task's predicate; LIBERO's: 5 settling
# steps; ours: the generated demos (init states >= 10), both views. As for the in-distribution
# 10-init-state preset, the rows can run as two processes into one out_dir (each task's result is
# kept as it lands):
#   amplify-wm experiment policy --config configs/experiments/libero_object_zero_shot_10_cpu.yaml --only '["bc", "expert"]'
#   amplify-wm experiment policy --config configs/experiments/libero_object_zero_shot_10_cpu.yaml --only '["amplify"]'
name: libero_object_zero_shot_10_cpu
description: "LIBERO-Object zero-shot, the paper's protocol: forward model on the videos of all 10 tasks; inverse models on the actions of 7; evaluated on the 3 held-out tasks x init states 0-9."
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
  - {name: amplify, method: AMPLIFY, x: held-out tasks, forward: all_videos, inverse: configs/inverse/libero_object.yaml,
     overrides: {train.progress: false}}
  - {name: bc, method: BC, x: held-out tasks, inverse: configs/inverse/libero_object_bc.yaml,
     overrides: {train.progress: false}}
eval: configs/eval/libero.yaml
eval_overrides: {libero: {suite: libero_object, episodes: 10}, num_workers: 1, progress: false}
x_label: split
stages_dir: runs/experiments/stages_libero_zs
out_dir: runs/experiments/libero_object_zero_shot_10_cpu
