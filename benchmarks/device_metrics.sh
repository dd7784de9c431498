#!/usr/bin/env bash
# The metric checks that need a GPU (issue 6), on a bare GPU machine: python3 with torch, numpy and Pillow
# (scikit-image for the SSIM check), this checkout, and .device-kit/ from benchmarks/device_kit.sh. The
# package runs from src/ (the metrics need only torch, numpy and Pillow); nothing is installed or fetched.
#
#   bash benchmarks/device_metrics.sh             # correctness on cuda, then batched vs loop throughput
#
# Knobs: DEVICE (cuda), PYTHON (python3), FRAMES (32), CHUNK (16), REPEATS (5).
set -euo pipefail
cd "$(dirname "$0")/.."
KIT=$PWD/.device-kit
[ -f "$KIT/lpips/alexnet.ckpt" ] || { echo "no $KIT/lpips/alexnet.ckpt: run benchmarks/device_kit.sh here and carry .device-kit" >&2; exit 2; }
PYTHON=${PYTHON:-python3}
DEVICE=${DEVICE:-cuda}
export PYTHONPATH=$PWD/src${PYTHONPATH:+:$PYTHONPATH} PIVOT_LPIPS_WEIGHTS=$KIT/lpips/alexnet.ckpt
PIVOT_CACHE_DIR=$(mktemp -d) && export PIVOT_CACHE_DIR
"$PYTHON" -c 'import torch; print("torch", torch.__version__, "cuda", torch.version.cuda, "available", torch.cuda.is_available())'
[ "$DEVICE" = cpu ] || nvidia-smi -L
"$PYTHON" benchmarks/metrics_device_check.py --device "$DEVICE" --lpips-images "$KIT/lpips"
"$PYTHON" benchmarks/metrics_throughput.py --device "$DEVICE" --frames "${FRAMES:-32}" --chunk-size "${CHUNK:-16}" --repeats "${REPEATS:-5}"
