# The video comparison at the tiny preset: AMPLIFY (text + motion codes) and the text-only AVDC baseline, the
# same steps and seed, then `eval video` on 110 of the held-out episodes' first windows (spread evenly), 1 seed.
set -e
cd "$(dirname "$0")/../.."
T="--train.progress false --train.resume true"
[ -f runs/video/tiny/model/model.safetensors ] || /usr/bin/time -v .venv/bin/amplify-wm train video \
  --config configs/video/tiny.yaml $T > runs/video_tiny.log 2>&1
[ -f runs/video/tiny_text/model/model.safetensors ] || /usr/bin/time -v .venv/bin/amplify-wm train video \
  --config configs/video/tiny.yaml $T --model.use_motion false --tokenizer null --out_dir runs/video/tiny_text \
  > runs/video_tiny_text.log 2>&1
/usr/bin/time -v .venv/bin/amplify-wm eval video --checkpoint runs/video/tiny --baseline runs/video/tiny_text \
  --forward runs/forward/experiments --seeds 1 --max_clips 110 > runs/eval_video_tiny.log 2>&1
