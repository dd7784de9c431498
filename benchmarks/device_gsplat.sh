#!/usr/bin/env bash
# The gsplat method's GPU check (issue 18) on a bare GPU machine: python3 with torch (and numpy, Pillow, SciPy,
# OpenCV, Numba, jaxtyping, rich, ninja, as the GPU image has them), nvcc for gsplat's kernels, this checkout,
# and .device-kit/gsplat from `bash benchmarks/device_kit.sh gsplat`. The kit's wheels are installed into a
# scratch folder without a package index; the package runs from src/. Then benchmarks/gsplat_device_check.py:
# gsplat's CUDA kernels built (or a clear message why not, exit 3), the CPU rasteriser against gsplat's CUDA one
# on the same Gaussians (images and gradients, exit 4 on a disagreement), one BM2 condition of the tiny scene
# trained and scored on CUDA, and the iterations per second on CUDA and on CPU.
#
#   bash benchmarks/device_gsplat.sh              # about 5 minutes on one H100, most of it the kernels' build
#   DEVICE=cpu INSTALL=0 PYTHON=.venv/bin/python ITERATIONS=20 bash benchmarks/device_gsplat.sh
#                                                 # a dry run here, without a GPU, with the project's venv
#
# Knobs: DEVICE (cuda), PYTHON (python3), ITERATIONS (3000), CPU_ITERATIONS (30), SITE (a scratch folder),
# INSTALL (1; 0 uses the interpreter's own packages: the kit's wheels are for the GPU image's CPython 3.12).
set -euo pipefail
cd "$(dirname "$0")/.."
KIT=$PWD/.device-kit/gsplat
[ -d "$KIT/wheels" ] && [ -f "$KIT/export/eval_cameras.json" ] || {
  echo "no $KIT: run 'bash benchmarks/device_kit.sh gsplat' here and carry .device-kit" >&2; exit 2; }
PYTHON=${PYTHON:-python3}
DEVICE=${DEVICE:-cuda}
if [ "${INSTALL:-1}" = 1 ]; then
  SITE=${SITE:-$(mktemp -d)}
  "$PYTHON" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target "$SITE" "$KIT"/wheels/*.whl
  export PYTHONPATH=$PWD/src:$SITE${PYTHONPATH:+:$PYTHONPATH}
else
  export PYTHONPATH=$PWD/src${PYTHONPATH:+:$PYTHONPATH}
fi
PIVOT_CACHE_DIR=$(mktemp -d) && export PIVOT_CACHE_DIR
for tool in nvcc ninja; do
  if command -v "$tool" >/dev/null; then echo "$tool: $(command -v "$tool")"; else echo "$tool: not found"; fi
done
[ "$DEVICE" = cpu ] || nvidia-smi -L
"$PYTHON" benchmarks/gsplat_device_check.py check --export "$KIT/export" --device "$DEVICE" \
  --iterations "${ITERATIONS:-3000}" --cpu-iterations "${CPU_ITERATIONS:-30}"
