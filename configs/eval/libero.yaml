# LIBERO's protocol (its lifelong/evaluate.py, the paper's): each task of a suite from LIBERO's
# fixed init states (20 of the 50 it ships per task), 5 zero actions to let the objects settle,
# then at most 600 control steps at 20 Hz; success = the task's predicate. The policy acts every
# control step (bundle it with --frame_stride 1 --sim_hz 20) on its own cameras (agentview,
# eye_in_hand). Needs `pip install libero`, LIBERO_CONFIG_PATH and LIBERO's assets, bddl_files and
# init_files; without them it stops before anything loads, naming what is missing.
#   LIBERO_CONFIG_PATH=~/.libero amplify-wm eval policy --config configs/eval/libero.yaml --policy runs/policy/libero
simulator: libero
libero:
  suite: libero_10
  tasks: null        # all of the suite's tasks (10; libero_90: 90)
  episodes: 20
  first_init: 0
  settle_steps: 5
  max_env_steps: 600
cameras: null
frame_stride: 1
num_workers: 2
out_dir: runs/eval_policy/libero_10
