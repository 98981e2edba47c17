# Encoder comparison at equal training CPU time (~600 CPU-s each, from a 30-step pilot).
set -e
cd "$(dirname "$0")/../.."
B="--config configs/forward/experiments.yaml --train.progress false --train.resume true"
stage=forward root=runs/forward/encoders
source scripts/experiments/train_runs.sh  # run NAME OPTION...
run cnn --train.steps 1000 --train.eval_every 250 --train.save_every 250
run resnet18_trained --model.cond.vision_arch resnet18 --model.cond.vision_input_size 128 --model.cond.vision_lr_scale 0.1 \
  --train.steps 330 --train.eval_every 110 --train.save_every 110
run resnet18_frozen_random --model.cond.vision_arch resnet18 --model.cond.vision_frozen true --model.cond.augment_shift 0 \
  --train.steps 560 --train.eval_every 140 --train.save_every 140
