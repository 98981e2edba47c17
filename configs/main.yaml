# The main job (README): every stage of AMPLIFY at tiny size on a 2-core CPU, one report in ~20
# minutes (runs/main/report/report.html; its numbers are weak and it says so). 11 AVDC Meta-World
# tasks x 3 expert demos -> `sim` and `opencv` tracks -> tokenizer -> forward model + regression
# baseline -> inverse model (AMPLIFY, BC) in closed loop -> video diffusion (text + motion vs text).
#   amplify-wm run --config configs/main.yaml
out_dir: runs/main
data:
  out_dir: runs/main/data/metaworld
  episodes: 3
tracks:
  data: runs/main/data/metaworld
  out_dir: runs/main/tracks
trackers: [sim, opencv]
# Steps set by measurement (docs/RESULTS.md, "The main job"): the tokenizer's sampled points make its
# step ~1/6 as costly; 800 forward and regressor steps instead of 400 cost ~5 min and put the
# forward model ahead of the regression in 1 of 3 training seeds, so they stay at 400; at 300 steps
# the video models beat copying the first frame, at 200 they do not.
tokenizer: {config: configs/tokenizer/tiny.yaml, overrides: {train.steps: 1000, train.eval_every: 500, train.save_every: 500}}
# The forward model and the regressor train side by side, one process and one thread each, reading
# their windows in their own process (num_workers 0): on 2 cores that is faster than in turn on two
# threads with loader workers (benchmarks/bench_side_by_side.py).
side_by_side: true
forward: {config: configs/forward/tiny.yaml, overrides: {train.steps: 400, train.eval_every: 200, train.save_every: 400, train.num_workers: 0}}
regressor: {config: configs/regressor/tiny.yaml, overrides: {train.steps: 400, train.eval_every: 200, train.save_every: 400, train.num_workers: 0}}
branches:
  policy: {experiment: configs/experiments/main.yaml}
  video:
    train: configs/video/tiny.yaml
    overrides: {train.steps: 300, train.batch_size: 8, train.eval_every: 150, train.eval_batches: 4, train.save_every: 150}
    eval: {seeds: 1, controls: true}
