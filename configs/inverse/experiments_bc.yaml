# Behaviour cloning baseline of the experiments: experiments.yaml without motion codes (the paper's
# "inverse only"), so no tokenizer and no forward model; data and optimisation the same.
base: experiments.yaml
tokenizer: null
forward: null
model: {use_codes: false}
finetune_steps: 0
finetune_lr: null  # no phase 2
out_dir: runs/inverse/experiments_bc
