# Sourced by encoders.sh and tokenizer_study.sh (not run on its own), from the repository root, with
# `stage` (the stage `amplify-wm train` trains), `root` (the runs' folder) and `B` (the options every
# run shares) set. Defines `run NAME OPTION...`: `amplify-wm train $stage $B --out_dir $root/NAME
# OPTION...` under /usr/bin/time -v, its output in $root/NAME.log; skipped once the run has its model.
run() { name=$1; shift; [ -f $root/$name/model/model.safetensors ] && return 0
  /usr/bin/time -v .venv/bin/amplify-wm train $stage $B --out_dir $root/$name "$@" > $root/$name.log 2>&1; }
mkdir -p "$root"
