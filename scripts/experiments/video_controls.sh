# Does the tiny motion video model use its motion tokens when sampling? The RESULTS "Video branch"
# evaluation (110 held-out first windows, 1 seed, DDIM-10, same noise for every condition) with
# `--controls true`: adds text + the true tokens of another clip (shuffled_tokens; donor of clip k is
# clip (k + n//2) mod n) and, per token condition, the paired per-clip differences to true_tokens,
# among them the mean |true-token sample - shuffled-token sample| (0 = the tokens are ignored).
# Needs the two models of scripts/experiments/video_tiny.sh. Writes runs/video/tiny/eval_video_val_controls.{json,gif};
# the log (with /usr/bin/time's wall time and peak memory) goes to stdout/stderr.
set -e
cd "$(dirname "$0")/../.."
OMP_NUM_THREADS=1 /usr/bin/time -v .venv/bin/amplify-wm eval video --checkpoint runs/video/tiny \
  --baseline runs/video/tiny_text --forward runs/forward/experiments --seeds 1 --max_clips 110 --controls true \
  --out runs/video/tiny/eval_video_val_controls.json
