# Tokenizer ablation at equal CPU time: what holds the tiny tokenizer at zero
# motion. Every run is the main job's tokenizer on the main job's 22 training demos with the
# paper's recipe (`base`: configs/tokenizer/tiny.yaml with its own switches, decoding included,
# turned back off) and
# one change, trained for about 300 CPU-seconds on one thread (the main job's old tokenizer
# budget): each run's step count is set from its measured cost per step, so a cheaper step buys
# more steps. Validation: every held-out window (257), all and moving points, four times per run;
# `eval tokenizer` then adds codebook usage and perplexity.
#   bash scripts/experiments/tokenizer_ablation.sh            # after `amplify-wm run` (its data and sim tracks)
#   .venv/bin/python scripts/experiments/tokenizer_ablation_report.py runs/tokenizer/ablation \
#       --plot docs/figures/tokenizer_ablation_cpu.png --json docs/benchmarks/tokenizer_ablation.json
# One run at a time, one thread (another job may use the other core); each is resumable and
# skipped once evaluated.
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
out=runs/tokenizer/ablation
PAPER="--model.point_embedding learned --model.train_points null --model.moving_point_fraction null --model.decode argmax"
mkdir -p $out
run() { name=$1 steps=$2; shift 2
  [ -f $out/$name/eval_tokenizer_val.json ] && return 0
  every=$((steps / 4)); warm=$((steps / 3 < 100 ? steps / 3 : 100))
  .venv/bin/amplify-wm train tokenizer --config configs/tokenizer/tiny.yaml $PAPER --out_dir $out/$name \
    --train.steps $steps --train.warmup_steps $warm --train.eval_every $every --train.save_every $every \
    --train.eval_batches null --train.progress false --train.resume true --train.num_workers 2 "$@" > $out/$name.log 2>&1
  .venv/bin/amplify-wm eval tokenizer --checkpoint $out/$name --gif false >> $out/$name.log 2>&1; }
# Costs per step at batch 16, one thread (CPU s): all 400 points 1.05, 64 sampled points 0.18,
# hidden 256 1.69; batch 64 four times batch 16.
run base 280
run sample64_moving0.5 1600 --model.train_points 64 --model.moving_point_fraction 0.5
run position 280 --model.point_embedding position
run position_sample64_moving0.5 1600 --model.point_embedding position --model.train_points 64 --model.moving_point_fraction 0.5
run sample64 1600 --model.train_points 64                     # sampling alone, uniform over points
run zero_w0.05 280 --model.zero_class_weight 0.05             # loss: the reference's unused zero-class weight
run focal2 280 --model.focal_gamma 2.0                        # loss: focal
run lr3e-3 280 --train.lr 3.0e-3                              # optimisation: learning rate
run batch64 70 --train.batch_size 64                          # optimisation: batch size
run vel0.25_fsq3 280 --model.velocity_scale 0.25 --model.fsq_scale 3.0   # scaling into the encoder and FSQ
