#!/usr/bin/env bash
# Create .venv and install Falcon with every extra (envs, dev tools). CPU torch 2.13.0 is installed first
# so nothing can pull a CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-$(command -v python3.11 || command -v python3)}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "torch==2.13.0"
# setuptools' note on editable installs (a same-named folder in the working directory could shadow the package:
# `envs` checks for exactly that at import) is a UserWarning of the build backend; it is silenced here, nothing else.
PYTHONWARNINGS="ignore::UserWarning" .venv/bin/python -m pip install -q -e ".[all]"
.venv/bin/python -c "import torch; assert torch.__version__.startswith('2.13.0'), torch.__version__; print('torch', torch.__version__)"
# A small second environment with pymunk 6, the physics of Diffusion Policy's PushT data, for tests/test_pymunk6.py
# (envs.pusht runs on pymunk 6 and 7; this one holds only what envs.pusht needs: no torch).
if [ ! -x .venv-pymunk6/bin/python ]; then
  "$PY" -m venv .venv-pymunk6
fi
.venv-pymunk6/bin/python -m pip install -q "pymunk==6.11.1" "numpy>=1.26,<2" "gymnasium>=1.0,<2" "shapely>=2"
.venv-pymunk6/bin/python -c "import pymunk; print('second environment: pymunk', pymunk.version)"
