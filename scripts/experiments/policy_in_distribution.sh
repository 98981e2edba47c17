# Issue 10, in-distribution, at a reduced scale that fits this 2-core machine: the AMPLIFY inverse
# model (1500 steps on the tokenizer's codes + 500 on the forward model's plans) and BC (the same
# model without codes, 2000 steps), then AVDC's 11 tasks x 3 cameras with 3 seeds each (99
# rollouts per policy, same seeds for all) for AMPLIFY, BC and the scripted expert.
set -e
cd "$(dirname "$0")/../.."
T="--train.progress false --train.resume true --train.eval_every 500"
[ -f runs/inverse/experiments/model/model.safetensors ] || /usr/bin/time -v .venv/bin/amplify-wm train inverse \
  --config configs/inverse/experiments.yaml $T --train.steps 1500 --finetune_steps 500 > runs/inverse_experiments.log 2>&1
[ -f runs/inverse/experiments_bc/model/model.safetensors ] || /usr/bin/time -v .venv/bin/amplify-wm train inverse \
  --config configs/inverse/experiments_bc.yaml $T --train.steps 2000 > runs/inverse_experiments_bc.log 2>&1
[ -d runs/policy/amplify ] || .venv/bin/amplify-wm bundle policy --tokenizer runs/tokenizer/experiments \
  --forward runs/forward/experiments --inverse runs/inverse/experiments --out runs/policy/amplify
[ -d runs/policy/bc ] || .venv/bin/amplify-wm bundle policy --inverse runs/inverse/experiments_bc --out runs/policy/bc
E="--config configs/eval/avdc.yaml --seeds 3 --progress false"
for p in expert amplify bc; do
  src=runs/policy/$p; [ $p = expert ] && src=expert
  /usr/bin/time -v .venv/bin/amplify-wm eval policy $E --policy $src --out_dir runs/eval_policy/avdc3_$p > runs/eval_policy_avdc3_$p.log 2>&1
done
