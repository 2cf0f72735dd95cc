#!/usr/bin/env bash
# Runs scripts/mitsuba_reference.py (Mitsuba 3 `path` reference renders) in the
# Mitsuba environment that `ppm-drive setup mitsuba` (or scripts/install-deps.sh)
# creates: $PPM_DRIVE_MITSUBA_VENV, else $XDG_DATA_HOME/ppm-drive/mitsuba-venv,
# else ~/.local/share/ppm-drive/mitsuba-venv. Dr.Jit is pointed at Debian's
# libLLVM 19 so that the llvm_ad_rgb variant works.
# See the top of mitsuba_reference.py for the commands and options.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
data="${XDG_DATA_HOME:-$HOME/.local/share}"
venv="${PPM_DRIVE_MITSUBA_VENV:-$data/ppm-drive/mitsuba-venv}"
py="$venv/bin/python"
if [ ! -x "$py" ]; then
    echo "mitsuba-reference: no Mitsuba environment at $venv; run \`ppm-drive setup mitsuba\` or scripts/install-deps.sh" >&2
    exit 2
fi
if [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
    for so in /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 /usr/lib/x86_64-linux-gnu/libLLVM-19.so \
              /usr/lib/llvm-19/lib/libLLVM.so.1 /usr/lib/llvm-19/lib/libLLVM-19.so; do
        if [ -e "$so" ]; then export DRJIT_LIBLLVM_PATH="$so"; break; fi
    done
fi
exec "$py" "$repo/scripts/mitsuba_reference.py" "$@"
