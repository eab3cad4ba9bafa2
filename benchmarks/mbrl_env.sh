#!/usr/bin/env bash
# The separate venv that benchmarks/mbrl_mbpo.py runs in: mbrl-lib 0.2.0 (PyPI package `mbrl`)
# and what its MBPO imports, pinned, from the registry.
#
#   bash benchmarks/mbrl_env.sh [VENV]      (default: .venv-mbrl in the repository root)
#   VENV/bin/python -m benchmarks.mbrl_mbpo --env HalfCheetah-v5 ...
#
# Why not `pip install mbrl`: mbrl 0.2.0 requires hydra-core==1.0.3, omegaconf<2.1 and
# gymnasium==0.26.3. Hydra 1.0.x does not import on Python 3.11 (its dataclasses have mutable
# defaults, which 3.11 refuses), and gymnasium 0.26 has no v5 MuJoCo tasks. So mbrl is
# installed with --no-deps and its runtime needs are pinned here: Hydra 1.3.2 with omegaconf
# 2.3.0 (the first Hydra for 3.11; mbrl_mbpo.py sets `_recursive_: false` to keep Hydra 1.0's
# instantiate semantics), and the project's own gymnasium/mujoco/numpy, so that the tasks are
# the same code as DCPU's and SAC's. tensorboard, jupyter, pytest and sk-video, which mbrl
# also requires, are not imported on MBPO's path and are left out.
#
# torch is pinned to 2.13.0, the CPU build this workplace's pip finds as a local wheel: a bare
# `torch` would pull a CUDA build of several GB.
#
# Idempotent: a venv whose recorded pins are these and that imports mbrl's MBPO is left alone.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${1:-$ROOT/.venv-mbrl}"
PYTHON="${PYTHON:-python3.11}"

PINS=(
  "torch==2.13.0"
  "numpy==2.4.6"
  "gymnasium==1.4.0"
  "mujoco==4.1.0"
  "hydra-core==1.3.2"
  "omegaconf==2.3.0"
  "termcolor==3.4.0"
  "imageio==2.38.2"
  "tqdm==4.70.1"
)
MBRL="mbrl==0.2.0"
STAMP="$VENV/mbrl-pins.txt"
WANTED="$(printf '%s\n' "$MBRL" "${PINS[@]}")"
CHECK="import mbrl.algorithms.mbpo, mbrl.env.termination_fns, mbrl.util.common, gymnasium; gymnasium.make('HalfCheetah-v5')"

if [[ -x "$VENV/bin/python" && -f "$STAMP" && "$(cat "$STAMP")" == "$WANTED" ]] && "$VENV/bin/python" -c "$CHECK" 2>/dev/null; then
  echo "$VENV is up to date ($MBRL)"
  exit 0
fi

if [[ ! -x "$VENV/bin/python" ]]; then
  "$PYTHON" -c 'import sys; assert sys.version_info[:2] == (3, 11), sys.version' \
    || { echo "$PYTHON is not Python 3.11: set PYTHON=" >&2; exit 1; }
  "$PYTHON" -m venv "$VENV"
fi
# The pins first, with their own dependencies resolved; then mbrl alone, past its old pins.
"$VENV/bin/python" -m pip install --quiet "${PINS[@]}"
"$VENV/bin/python" -m pip install --quiet --no-deps "$MBRL"
"$VENV/bin/python" -c "$CHECK"
echo "$WANTED" > "$STAMP"
echo "$VENV is ready ($MBRL); run: $VENV/bin/python -m benchmarks.mbrl_mbpo --help"
