# LIBERO evaluation, each part labelled by whose it is (policy/libero_eval.py):
#   paper's: at most 500 control steps at 20 Hz; 10 rollouts per task from init states 0-9
#            (libero_90: 1 per task); success = the task's predicate.
#   LIBERO's (lifelong/evaluate.py): its fixed init states; 5 settling steps, arm still, gripper open.
#   ours: frames turned upright the way the policy's training frames were (the bundle's
#         frame_orientation; the true view, flip_vertical, by default).
# The policy acts every control step (bundle it with --frame_stride 1 --sim_hz 20) on its own
# cameras (agentview, eye_in_hand). Needs the libero extra (bash scripts/setup.sh libero); without
# it, it stops before anything loads, naming what is missing.
#   amplify-wm eval policy --config configs/eval/libero.yaml --policy runs/policy/libero
simulator: libero
libero:
  suite: libero_10
  tasks: null        # all of the suite's tasks (10; libero_90: 90)
  # episodes (init states per task) unset: the paper's 10, and 1 for libero_90
  first_init: 0
  settle_steps: 5
  max_env_steps: 500
cameras: null
frame_stride: 1
out_dir: runs/eval_policy/libero_10
