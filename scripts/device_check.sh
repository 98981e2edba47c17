#!/usr/bin/env bash
# One prepared GPU check of the paper-scale presets (<= 8 minutes on one H100), written to one JSON:
# the policy's control-step latency, KV-cached vs recomputed sampling, every stage's paper model
# trained in bf16 on synthetic batches, and the paper tokenizer's moving-point Δ_AUC vs zero motion.
# Offline: random-init encoders, synthetic text embeddings; nothing is downloaded.
#
#   bash scripts/device_check.sh --out device_check.json
#   bash scripts/device_check.sh --smoke --device cpu --out smoke.json   # tiny sizes, CPU, < 1 minute
#
# Python: $PYTHON, else the project's .venv, else python3. Every flag: scripts/device_check.py --help.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
PY="${PYTHON:-}"
if [ -z "$PY" ]; then
  if [ -x "$ROOT/.venv/bin/python" ]; then PY="$ROOT/.venv/bin/python"; else PY=python3; fi
fi
export HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
exec "$PY" "$ROOT/scripts/device_check.py" "$@"
