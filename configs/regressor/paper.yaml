# The regression baseline at the paper's forward-model scale (same conditioning and schedule).
base: ../common/paper.yaml
text: {name: t5}
model: {cond: {num_views: 2}}
out_dir: runs/regressor/paper
