# What the libero_object stage presets share: the generated libero_object dataset, both views in
# every sample (agentview, eye_in_hand, as the paper's LIBERO models), a shorter CPU schedule.
#   amplify-wm data libero --suite libero_object --out_dir data/libero_object --episodes 10
#   amplify-wm tracks --source libero --data data/libero_object --tracker sim --out_dir data/tracks/libero_object_sim
base: experiments.yaml
data:
  source: libero
  data: data/libero_object
  tracks: data/tracks/libero_object_sim
  views: [agentview, eye_in_hand]
  view_samples: false
train: {steps: 1200, eval_every: 400, eval_batches: 20, save_every: 200}
