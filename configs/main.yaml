# The main job (README): every stage of AMPLIFY at tiny size on a 2-core CPU, one report.
#   amplify-wm run --config configs/main.yaml
# 11 AVDC Meta-World tasks x 3 expert demos (`corner` camera; 2 train, 1 held out per task) ->
# `sim` and `opencv` tracks -> tokenizer -> forward model + regression baseline -> inverse model
# (AMPLIFY and BC) in closed loop beside the scripted expert -> video diffusion (text + motion vs
# text only) -> runs/main/report/report.html. Steps are cut from the tiny presets so the whole
# job fits in ~20 minutes: the numbers are weak and the report says so.
out_dir: runs/main
data:
  out_dir: runs/main/data/metaworld
  episodes: 3
tracks:
  data: runs/main/data/metaworld
  out_dir: runs/main/tracks
trackers: [sim, opencv]
# Steps per stage (measured on a fresh clone, docs/RESULTS.md): the tokenizer's sampled training
# points make its step ~1/6 as costly, so it gets 1000 steps; the forward model and its regression
# baseline 400 steps each (the same for both). The two video models (the tiny preset's first-frame
# switch, target residual) train 300 steps of 8 clips side by side, one thread each: at that budget
# text + tokens beat copying the first frame on PSNR and SSIM on the held-out clips (docs/RESULTS.md,
# "The first-frame switch"), where 200 steps fall short on SSIM.
tokenizer:
  config: configs/tokenizer/tiny.yaml
  overrides: {train.steps: 1000, train.eval_every: 500, train.save_every: 500}
forward:
  config: configs/forward/tiny.yaml
  overrides: {train.steps: 400, train.eval_every: 200, train.save_every: 400}
regressor:
  config: configs/regressor/tiny.yaml
  overrides: {train.steps: 400, train.eval_every: 200, train.save_every: 400}
branches:
  policy:
    experiment: configs/experiments/main.yaml
  video:
    train: configs/video/tiny.yaml
    overrides: {train.steps: 300, train.batch_size: 8, train.eval_every: 150, train.eval_batches: 4,
                train.save_every: 150}
    eval: {seeds: 1, controls: true}
