#!/usr/bin/env bash
# Create .venv and install amplify-wm with the simulation and test extras, from scratch.
# torch 2.14.1 / torchvision 0.29.1: the newest pip may take on the reference CPU machines
# (they lie on local disk there); elsewhere pip fetches them from PyPI.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "torch==2.14.1" "torchvision==0.29.1"
.venv/bin/python -m pip install -q -e ".[sim,text,dev]"
