#!/usr/bin/env bash
# Create (or refresh) .venv with everything the package needs, then install the package on top.
# Idempotent: a second run only re-checks the requirements. pip's own output (and its progress
# bars on a terminal) shows what the first run, which takes minutes, is doing.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
stamp=.venv/.requirements.sha
want=$(cat requirements.txt requirements-noble.txt setup.py | sha256sum | cut -d' ' -f1)
if [ ! -x .venv/bin/python ]; then
    echo "setup_venv: creating .venv with $PYTHON"
    "$PYTHON" -m venv .venv
fi
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    echo "setup_venv: installing requirements.txt into .venv (the first time: a few minutes)"
    .venv/bin/python -m pip install --upgrade pip
    .venv/bin/python -m pip install -r requirements.txt
    echo "setup_venv: installing forklift_nav (editable)"
    .venv/bin/python -m pip install --no-deps --no-build-isolation -e .
    echo "setup_venv: installing Ubuntu Noble's cryptography into .venv/noble (the keystore test)"
    .venv/bin/python -m venv .venv/noble
    .venv/noble/bin/python -m pip install -r requirements-noble.txt
    echo "$want" > "$stamp"
    echo "setup_venv: .venv is ready"
fi
