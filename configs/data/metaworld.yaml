# Scripted-expert demonstrations on AVDC's eleven Meta-World tasks (defaults of MetaWorldDataConfig).
out_dir: data/metaworld
episodes: 5
cameras: [corner]
image_size: [128, 128]
frame_stride: 4   # 80 Hz / 4 = 20 Hz: a 16-frame window spans 0.8 s, as in the paper
