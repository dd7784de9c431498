#!/usr/bin/env bash
# The system packages the tests need that pip cannot install, checked by what the tests use (an executable,
# a shared library, a font folder) and installed with apt-get where that is possible (Debian/Ubuntu, as root).
# Elsewhere it prints the exact command and stops: a test skipped for a missing package would hide it.
#   chromium, fonts-liberation   the viewer's tests in a real headless browser
#   libimage-exiftool-perl       ExifTool, the cross-check of the DJI photo writer and reader
#   libusb-1.0-0                 linked by open3d, which nerfstudio's dataparser imports (PIVOT_SKIP_NERFSTUDIO=1 skips it)
# Usage: scripts/system-packages.sh [--check]   (--check: report only, install nothing)
set -euo pipefail

has_library() { ldconfig -p 2>/dev/null | grep -q "$1"; }

missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
[ -d /usr/share/fonts/truetype/liberation ] || missing+=(fonts-liberation)
command -v exiftool >/dev/null 2>&1 || missing+=(libimage-exiftool-perl)
if [ "${PIVOT_SKIP_NERFSTUDIO:-0}" != 1 ]; then
  has_library 'libusb-1\.0\.so\.0' || missing+=(libusb-1.0-0)
fi

if [ ${#missing[@]} -eq 0 ]; then
  echo "system packages: all present"
  exit 0
fi
command_line="apt-get update && apt-get install -y --no-install-recommends ${missing[*]}"
if [ "${1:-}" = "--check" ]; then
  echo "system packages missing: ${missing[*]}" >&2
  echo "install them with: sudo sh -c '$command_line'" >&2
  exit 1
fi
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null 2>&1; then
  why="not root"
  command -v apt-get >/dev/null 2>&1 || why="no apt-get (not Debian or Ubuntu)"
  {
    echo "error: the tests need system packages that are not installed: ${missing[*]}"
    echo "  and this script cannot install them here ($why)."
    if command -v apt-get >/dev/null 2>&1; then
      echo "  Run as root:  sudo sh -c '$command_line'"
    else
      echo "  Install the equivalents with your package manager (Debian names: ${missing[*]}):"
      echo "  a 'chromium' executable on PATH, the Liberation fonts, ExifTool ('exiftool' on PATH) and libusb 1.0."
    fi
    echo "  then run make test again."
  } >&2
  exit 1
fi
echo "system packages: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "system packages: installed ${missing[*]}"
