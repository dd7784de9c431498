"""A method from another package, registered by its entry point only, runs through `pivot bench run`.

The package is docs/methods.md's example, taken from its code blocks, so the documented plugin is the one tested.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

from pivot_testbed import jsonio
from pivot_testbed.bench.methods.registry import ENTRY_POINT_GROUP
from pivot_testbed.bench.results import MANIFEST_FILE

DOC = Path(__file__).resolve().parents[3] / "docs" / "methods.md"

SPEC = """
name = "plugin"
methods = ["flat"]
seeds = [0]
[benchmarks.BM2]
train = ["orbit_inward_*"]
holdout = 0.15
conditions = [{ poses = "OO" }]
"""


def _install_documented_plugin(site: Path) -> str:
    """Write the example package of docs/methods.md into `site` as pip would install it; returns the method name."""
    blocks = re.findall(r"```(toml|python)\n# ([\w./]+\w)[^\n]*\n(.*?)```", DOC.read_text(), flags=re.S)
    files = {path: body for kind, path, body in blocks if kind == "python"}
    assert set(files) == {"pivot_flat/__init__.py", "pivot_flat/method.py"}, sorted(files)
    for path, body in files.items():
        (site / path).parent.mkdir(parents=True, exist_ok=True)
        (site / path).write_text(body)
    pyproject = next(body for kind, _, body in blocks if kind == "toml")
    entry_points = tomllib.loads(pyproject)["project"]["entry-points"][ENTRY_POINT_GROUP]
    info = site / "pivot_flat-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: pivot-flat\nVersion: 0.1\n")
    lines = "".join(f"{name} = {value}\n" for name, value in entry_points.items())
    (info / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\n{lines}")
    (name,) = entry_points
    return str(name)


def test_a_method_installed_by_entry_point_runs_through_pivot_bench_run(tiny_scene: Path, tmp_path: Path) -> None:
    site = tmp_path / "site-packages"
    name = _install_documented_plugin(site)
    spec = tmp_path / "plugin.toml"
    spec.write_text(SPEC)
    out = tmp_path / "runs"
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")]))
    command = [
        "bench",
        "run",
        str(spec),
        "--scene",
        str(tiny_scene),
        "--out",
        str(out),
        "--method-option",
        "flat.gain=0.5",
    ]
    code = f"import sys\nfrom pivot_testbed.cli.main import main\nsys.argv = ['pivot', *{command!r}]\nmain()\n"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment, check=False)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]

    table = pd.read_parquet(out / "results.parquet")
    assert set(table["method"]) == {name} and len(table) > 0
    assert np.isfinite(table["psnr"]).all() and (table["psnr"] > 0).all()
    (manifest,) = out.glob(f"BM2/*/{name}/*/seed-0/{MANIFEST_FILE}")
    assert jsonio.read_json(manifest)["method"] == {"name": name, "version": 1, "gain": 0.5}

    bad = [*command[:-1], "flat.brightness=2"]
    code = f"import sys\nfrom pivot_testbed.cli.main import main\nsys.argv = ['pivot', *{bad!r}]\nmain()\n"
    refused = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment, check=False)
    assert refused.returncode != 0 and "unknown flat options ['brightness']" in refused.stdout + refused.stderr
