"""Pillow writes PNGs after pycolmap is loaded, whatever the import order inside the package."""

from __future__ import annotations

import subprocess
import sys


def test_png_encoding_survives_pycolmap() -> None:
    code = (
        "import pivot_testbed.sfm.database, io, numpy as np\n"
        "from PIL import Image\n"
        "buffer = io.BytesIO()\n"
        "Image.fromarray(np.zeros((64, 64, 3), np.uint8) + 7).save(buffer, format='PNG')\n"
        "print(len(buffer.getvalue()))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
