"""The plugin's import-time fixes in the nerfstudio environment: torchvision imports, and nerfstudio's LPIPS
(torchmetrics) with the offline AlexNet weights gives the official LPIPS v0.1 reference distances."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from pivot_testbed.bench.methods.nerfstudio import alexnet_features, subprocess_environment

PROBE = """
import json, sys
import numpy as np, torch, torchvision
from PIL import Image
from torchmetrics.image.lpip import LearnedPerceptualImagePatchSimilarity

try:
    torchvision.ops.nms(torch.zeros(1, 4), torch.zeros(1), 0.5)
    nms = "ran"
except RuntimeError as error:
    nms = str(error)
lpips = LearnedPerceptualImagePatchSimilarity(normalize=True)  # what nerfacto and splatfacto build
def load(name):
    image = np.asarray(Image.open(f"{sys.argv[1]}/{name}").convert("RGB"), dtype=np.float32) / 255.0
    return torch.from_numpy(image).permute(2, 0, 1)[None]
reference = load("ex_ref.png")
distances = [float(lpips(reference, load(name))) for name in ("ex_p0.png", "ex_p1.png")]
print(json.dumps({"has_ops": torchvision.extension._has_ops(), "nms": nms, "lpips": distances}))
"""


def test_torchvision_imports_and_lpips_has_the_reference_weights(ns_env: Path, fixtures_dir: Path) -> None:
    command = [str(ns_env / "bin/python"), "-c", PROBE, str(fixtures_dir / "lpips")]
    env = subprocess_environment(alexnet_features())
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if not result["has_ops"]:  # the CPU torch beside torchvision's CUDA build: torchvision's own error when called
        assert result["nms"].startswith("Couldn't load custom C++ ops")
    assert abs(result["lpips"][0] - 0.722) < 1e-3 and abs(result["lpips"][1] - 0.138) < 1e-3
