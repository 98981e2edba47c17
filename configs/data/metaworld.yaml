# Scripted-expert demonstrations on AVDC's eleven Meta-World tasks (the defaults: 5 per task, `corner`).
out_dir: data/metaworld
frame_stride: 4   # 80 Hz / 4 = 20 Hz: a 16-frame window spans 0.8 s, as in the paper
