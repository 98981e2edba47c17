# Behaviour cloning baseline of the experiments: the inverse model of experiments.yaml without
# motion codes (the paper's "inverse only"), so no tokenizer and no forward model; everything
# else, data and optimisation included, is the same.
base: experiments.yaml
tokenizer: null
forward: null
model: {use_codes: false}
finetune_steps: 0
finetune_lr: null  # no phase 2
out_dir: runs/inverse/experiments_bc
