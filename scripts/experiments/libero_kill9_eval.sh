#!/bin/bash
# Reliability check of a resumed LIBERO evaluation: it works in /tmp and leaves the repository alone.
# kill -9 in the middle of a LIBERO evaluation (real env, an untrained bundle), rerun; compare with an uninterrupted run.
cd "$(dirname "$0")/../.."; export OMP_NUM_THREADS=1 MUJOCO_GL=egl
rm -rf /tmp/k9e; mkdir -p /tmp/k9e
# The untrained bundle: the libero_object behaviour-cloning inverse model (LIBERO's cameras, proprio and
# actions) with seeded random weights, built as the stages build it, at LIBERO's 20 Hz with every frame.
.venv/bin/python -c "
import sys; sys.path.insert(0, 'benchmarks')
from pathlib import Path
from bench_policy import build_stages
from policy.runtime import save_bundle
dirs, _ = build_stages('libero_object', Path('/tmp/k9e/stages'), use_codes=False)
print(save_bundle('/tmp/k9e/bundle', None, None, dirs['inverse'], frame_stride=1, sim_hz=20.0))"
B=/tmp/k9e/bundle
A="--config configs/eval/libero.yaml --policy $B --libero.suite libero_object --libero.tasks [0,1] --libero.episodes 2 --libero.max_env_steps 30 --video false --num_workers 0 --progress false"
nice .venv/bin/amplify-wm eval policy $A --out_dir /tmp/k9e/full > /tmp/k9e/full.log 2>&1
nice .venv/bin/amplify-wm eval policy $A --out_dir /tmp/k9e/kill > /tmp/k9e/kill1.log 2>&1 &
P=$!
while [ $(ls /tmp/k9e/kill/tasks/*.json 2>/dev/null | wc -l) -lt 1 ]; do sleep 2; done
sleep 10; kill -9 $P; sleep 1
echo "after kill:"; ls -la /tmp/k9e/kill /tmp/k9e/kill/tasks
nice .venv/bin/amplify-wm eval policy $A --out_dir /tmp/k9e/kill > /tmp/k9e/kill2.log 2>&1
echo "after rerun:"; ls -la /tmp/k9e/kill/tasks
.venv/bin/python - <<'PY'
import json
a = json.load(open("/tmp/k9e/full/results.json")); b = json.load(open("/tmp/k9e/kill/results.json"))
for k in ("mean_success", "episodes"):
    print(k, "equal:", a[k] == b[k], a[k])
for t in a["tasks"]:
    ea = json.load(open(f"/tmp/k9e/full/tasks/{t.replace('/', '_')}.json"))["episodes"]
    eb = json.load(open(f"/tmp/k9e/kill/tasks/{t.replace('/', '_')}.json"))["episodes"]
    strip = lambda es: [{k: v for k, v in e.items() if "second" not in k and "time" not in k} for e in es]
    print(t, "episodes equal (timings aside):", strip(ea) == strip(eb), strip(ea)[0])
PY
