# Tokenizer study: what limits the moving points - class imbalance, capacity,
# learning rate, data. Each run: the experiments preset for 200 steps x 32 (cosine, warm-up 20),
# validated on the same 1280 held-out windows (all points and moving points) at steps 100 and 200.
# One run at a time on 2 cores; each is resumable and skipped once finished.
set -e
cd "$(dirname "$0")/../.."
B="--config configs/tokenizer/experiments.yaml --train.steps 200 --train.warmup_steps 20 --train.eval_every 100 --train.save_every 100 --train.progress false --train.resume true"
stage=tokenizer root=runs/tokenizer/study
source scripts/experiments/train_runs.sh  # run NAME OPTION...
run base
run zero_w0.05 --model.zero_class_weight 0.05       # the reference's unused weight for the zero-motion class
run lr3e-3 --train.lr 3.0e-3
run data_7eps --data.episodes_per_task 7            # a third of the training episodes (validation unchanged)
run hidden256 --model.hidden 256                    # capacity
