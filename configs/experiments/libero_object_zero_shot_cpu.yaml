# LIBERO-Object zero-shot at CPU scale: the forward model saw the videos of all 10 tasks, the
# inverse models (AMPLIFY, BC) the actions of 7; evaluated on the other 3 from init states 0-2 (9
# rollouts per policy). Each held-out object has a training object of the same shape: ketchup (bbq
# sauce, tomato sauce), butter (cream cheese, chocolate pudding), orange juice (milk).
#   amplify-wm experiment policy --config configs/experiments/libero_object_zero_shot_cpu.yaml
base: libero_object_in_distribution_cpu.yaml
name: libero_object_zero_shot_cpu
description: "LIBERO-Object zero-shot at CPU scale: forward model on the videos of all 10 tasks; inverse models on the actions of 7; evaluated on the 3 held-out tasks x init states 0-2."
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
  - {name: amplify, method: AMPLIFY, x: held-out tasks, forward: all_videos, inverse: configs/inverse/libero_object.yaml, overrides: {train.progress: false}}
  - {name: bc, method: BC, x: held-out tasks, inverse: configs/inverse/libero_object_bc.yaml, overrides: {train.progress: false}}
eval_overrides: {libero: {episodes: 3}}
stages_dir: runs/experiments/stages_libero_zs
out_dir: runs/experiments/libero_object_zero_shot_cpu
