# LIBERO evaluation (policy/libero_eval.py): the paper's 500 control steps at 20 Hz, 10 rollouts
# per task from init states 0-9 (libero_90: 1), success = the task's predicate; LIBERO's fixed
# init states and 5 settling steps; frames turned upright as the policy's training frames were.
# The policy acts every control step (bundle it with --frame_stride 1 --sim_hz 20) on its own
# cameras. Needs the libero extra (bash scripts/setup.sh libero).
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
