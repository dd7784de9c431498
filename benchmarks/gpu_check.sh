#!/usr/bin/env bash
# GPU check: the metrics' throughput on the GPU (batched vs one frame per call), then the nerfstudio methods
# on BM2 OO and MM of the synthetic demo scene, splatfacto and nerfacto trained briefly on each, every
# evaluation camera rendered, scored with `pivot bench score`, one table.
#
# Needs one CUDA GPU with nvcc on PATH (gsplat 1.4 compiles its CUDA kernels on first use), python3 >= 3.11,
# make, and the package index for `make venv` / `make nerfstudio-env` (on PyPI, torch 2.13.0 is a CUDA
# build), or PIVOT_NERFSTUDIO_ENV naming an environment built by `make nerfstudio-env` on that machine.
#
#   bash benchmarks/gpu_check.sh                         # about 10 minutes on one H100 once the envs exist
#   SCENE=path/to/scene bash benchmarks/gpu_check.sh     # reuse a processed scene (skips synth + process)
#
# Knobs (environment variables): OUT (benchmarks/out/gpu_check), PRESET (demo), SCENE, CONDITIONS ("OO MM"),
# METHODS ("splatfacto nerfacto"), SPLATFACTO_ITERS (2000), NERFACTO_ITERS (2000), NERFACTO_ARGS and
# SPLATFACTO_ARGS (extra ns-train options), REQUIRE_GPU (1; 0 runs on CPU: a dry run, nerfacto only).
# Every step prints its seconds; logs are in $OUT/runs/<method>-<condition>/work/{ns-train,render}.log.
set -euo pipefail
cd "$(dirname "$0")/.."

OUT=${OUT:-benchmarks/out/gpu_check}
PRESET=${PRESET:-demo}
CONDITIONS=${CONDITIONS:-OO MM}
METHODS=${METHODS:-splatfacto nerfacto}
SPLATFACTO_ITERS=${SPLATFACTO_ITERS:-2000}
NERFACTO_ITERS=${NERFACTO_ITERS:-2000}
REQUIRE_GPU=${REQUIRE_GPU:-1}
export SPLATFACTO_ARGS=${SPLATFACTO_ARGS:-} NERFACTO_ARGS=${NERFACTO_ARGS:-}
export SPLATFACTO_ITERS NERFACTO_ITERS CONDITIONS METHODS
mkdir -p "$OUT"

step() { printf '\n== %s\n' "$*"; STEP_START=$SECONDS; }
done_step() { printf '   %d s\n' $((SECONDS - STEP_START)); }
TOTAL_START=$SECONDS

step "environments"
make venv
if [ -z "${PIVOT_NERFSTUDIO_ENV:-}" ]; then
  make nerfstudio-env
  export PIVOT_NERFSTUDIO_ENV=$PWD/.venv-nerfstudio
fi
NS_PY=$PIVOT_NERFSTUDIO_ENV/bin/python
"$NS_PY" -c 'import torch, nerfstudio; print("torch", torch.__version__, "cuda", torch.version.cuda, "gpu", torch.cuda.is_available())'
done_step

if [ "$REQUIRE_GPU" = 1 ]; then
  step "GPU and gsplat's CUDA kernels (compiled on first use; cached under TORCH_EXTENSIONS_DIR)"
  nvidia-smi -L
  "$NS_PY" -c 'import torch; assert torch.cuda.is_available(), "the nerfstudio environment sees no GPU"'
  "$NS_PY" -c 'from gsplat.cuda._backend import _C; assert _C is not None, "gsplat could not build its CUDA kernels"'
  done_step

  step "metric throughput on the GPU: PSNR+SSIM+LPIPS at 960x540, batched vs one frame per call"
  .venv/bin/python -c 'import torch; assert torch.cuda.is_available(), "the core environment sees no GPU"'
  .venv/bin/python benchmarks/metrics_throughput.py --device cuda --frames 32 --chunk-size 16 --repeats 5
  done_step
fi

if [ -z "${SCENE:-}" ]; then
  step "synthesize ($PRESET) and process"
  .venv/bin/pivot synth "$OUT/raw" --preset "$PRESET" --overwrite
  .venv/bin/pivot process "$OUT/raw" "$OUT/scene"
  SCENE=$OUT/scene
  done_step
fi
export SCENE OUT

step "export, train, render ($METHODS x $CONDITIONS)"
.venv/bin/python - <<'PY'
"""BM2's runs of the scene for the asked methods and conditions: the benchmark's own exports (one shared
normalization), with the per-frame camera models and the training downscale the nerfstudio methods read."""
import json
import os
import shlex
import time
from pathlib import Path

from pivot_testbed.bench.methods.nerfstudio import NerfstudioMethod
from pivot_testbed.bench.methods.protocol import read_eval_cameras
from pivot_testbed.bench.plan import resolve
from pivot_testbed.bench.runner import benchmark_normalizations, export_options
from pivot_testbed.bench.spec import load_spec
from pivot_testbed.export.api import export_scene
from pivot_testbed.scene.io import load_scene, scene_file

scene_dir = scene_file(os.environ["SCENE"]).parent
runs_dir = Path(os.environ["OUT"]) / "runs"
conditions = os.environ["CONDITIONS"].split()
models = os.environ["METHODS"].split()
resolved = resolve(load_spec("BM2"), load_scene(scene_dir), scene_dir, models)
for note in resolved.notes:
    print("note:", note)
plans = [p for p in resolved.runs if p.condition.poses in conditions and p.seed == 0]
missing = sorted(set(conditions) - {p.condition.poses for p in plans})
if missing:
    raise SystemExit(f"BM2 has no run for {missing} on this scene")
normalizations = benchmark_normalizations(plans)
records = []
for plan in plans:
    method = NerfstudioMethod.from_options(
        plan.method,
        max_num_iterations=int(os.environ[f"{plan.method.upper()}_ITERS"]),
        extra_args=shlex.split(os.environ[f"{plan.method.upper()}_ARGS"]),
        device="auto" if os.environ.get("REQUIRE_GPU", "1") == "1" else "cpu",
    )
    folder = runs_dir / f"{plan.method}-{plan.condition.poses}"
    options = export_options(plan, method)
    timings = {}
    mark = time.perf_counter()
    normalization = normalizations[(plan.benchmark, plan.scene_name)]
    export = export_scene(plan.scene_dir, folder / "export", options, normalization, overwrite=True)
    timings["export_s"] = time.perf_counter() - mark
    mark = time.perf_counter()
    method.train(export.out, folder / "work", plan.seed)
    timings["train_s"] = time.perf_counter() - mark
    cameras = read_eval_cameras(export.out)
    mark = time.perf_counter()
    method.render(export.out, folder / "work", cameras, folder / "renders")
    timings["render_s"] = time.perf_counter() - mark
    spent = ", ".join(f"{k} {v:.0f}" for k, v in timings.items())
    print(f"{folder.name}: {len(cameras)} evaluation cameras, {spent}", flush=True)
    records.append(
        {"run": folder.name, "method": plan.method, "condition": plan.condition.poses, "cameras": len(cameras),
         "iterations": method.config.max_num_iterations, **timings}
    )
(runs_dir / "timings.json").write_text(json.dumps(records, indent=1) + "\n")
PY
done_step

step "score (pivot bench score) and table"
for run in "$OUT"/runs/*/; do
  .venv/bin/pivot bench score "$run/export" "$run/renders" -o "$run/scores.csv" >/dev/null
done
.venv/bin/python - <<'PY'
import json
import os
from pathlib import Path

import pandas as pd

runs_dir = Path(os.environ["OUT"]) / "runs"
timings = {r["run"]: r for r in json.loads((runs_dir / "timings.json").read_text())}
rows = []
for run, record in sorted(timings.items()):
    scores = pd.read_csv(runs_dir / run / "scores.csv")
    rows.append(
        {"method": record["method"], "condition": record["condition"], "iterations": record["iterations"],
         "frames": len(scores), "psnr": scores.psnr.mean(), "ssim": scores.ssim.mean(), "lpips": scores.lpips.mean(),
         "train_s": record["train_s"], "render_s": record["render_s"]}
    )
table = pd.DataFrame(rows).sort_values(["method", "condition"])
table.to_csv(runs_dir / "table.csv", index=False)
print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
PY
done_step
printf '\ntotal %d s; table: %s\n' $((SECONDS - TOTAL_START)) "$OUT/runs/table.csv"
