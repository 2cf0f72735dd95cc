#!/usr/bin/env bash
# Installs every external program the ppm-drive test suite can use, so that no
# test skips. Idempotent: installs only what is missing, and is quick (no
# network) when everything is already there. Run as root (or with sudo) on
# Debian 12 / Ubuntu.
#
#   python3        runs tests/fixtures/fake_renderer.py, the stand-in photon
#                  mapper that the command-backend tests drive, and the
#                  Mitsuba 3 reference script.
#   povray         POV-Ray 3.7 (Debian's build, with OpenEXR output), the
#                  renderer of `--backend povray` and of tests/povray.rs.
#   python3-venv   (Debian, only if `python3 -m venv` fails) for the Mitsuba venv.
#   libatomic1     runtime library the mitsuba/drjit wheels link against.
#   libllvm19      the LLVM shared library that Mitsuba 3's vectorised
#                  `llvm_ad_rgb` variant JIT-compiles with. Older LLVMs (14,
#                  15) abort with "LLVM ERROR: Cannot select ... fminimum".
#                  Point Dr.Jit at it with
#                  DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1
#                  (scripts/mitsuba-reference.sh does this).
#   .venv-mitsuba  a Python venv at the repository root with the pinned
#                  Mitsuba 3 + Dr.Jit wheels from PyPI; used by
#                  scripts/mitsuba-reference.sh to render tests/data/references.
#
# Environment: PPM_DRIVE_SKIP_MITSUBA=1 skips libllvm19 and the venv.
set -euo pipefail

MITSUBA_VERSION=3.9.1
DRJIT_VERSION=1.5.0
LLVM_PKG=libllvm19

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo/.venv-mitsuba"

apt_updated=0
apt_install() {
    export DEBIAN_FRONTEND=noninteractive
    if [ "$apt_updated" = 0 ]; then
        apt-get update -qq
        apt_updated=1
    fi
    apt-get install -y -qq --no-install-recommends "$@"
}
have_deb() {
    dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q '^install ok installed$'
}

# --- python3, povray ---------------------------------------------------------
need_apt=()
command -v python3 >/dev/null 2>&1 || need_apt+=(python3)
command -v povray >/dev/null 2>&1 || need_apt+=(povray)

if [ ${#need_apt[@]} -gt 0 ]; then
    echo "install-deps: installing ${need_apt[*]} from Debian"
    apt_install "${need_apt[@]}"
fi
echo "install-deps: python3 $(python3 -c 'import sys; print(sys.version.split()[0])')"
echo "install-deps: $(HOME= povray --version 2>&1 | grep -m1 '^POV-Ray')"

# --- Mitsuba 3 (reference renders) --------------------------------------------
if [ "${PPM_DRIVE_SKIP_MITSUBA:-0}" = 1 ]; then
    echo "install-deps: PPM_DRIVE_SKIP_MITSUBA=1, skipping $LLVM_PKG and Mitsuba"
    exit 0
fi

# Debian packages: libllvm19 (Debian 12 main has 1:19.1.7-3~deb12u1) and
# libatomic1, which the mitsuba/drjit wheels link against and which a minimal
# Debian image lacks.
if command -v dpkg-query >/dev/null 2>&1; then
    need_deb=()
    for pkg in "$LLVM_PKG" libatomic1; do
        have_deb "$pkg" || need_deb+=("$pkg")
    done
    if [ ${#need_deb[@]} -gt 0 ]; then
        echo "install-deps: installing ${need_deb[*]} from Debian"
        apt_install "${need_deb[@]}"
    fi
    llvm_so="$(dpkg -L "$LLVM_PKG" | grep -E '/libLLVM\.so\.19(\.[0-9]+)*$' | head -n1 || true)"
    echo "install-deps: $LLVM_PKG ${llvm_so:-(library not found)}"
else
    echo "install-deps: not a Debian system; install LLVM 19 yourself and set DRJIT_LIBLLVM_PATH"
fi

# The venv. It counts as complete only if it imports the pinned versions.
venv_ok() {
    [ -x "$venv/bin/python" ] && "$venv/bin/python" - "$MITSUBA_VERSION" "$DRJIT_VERSION" <<'PY' 2>/dev/null
import sys, importlib.metadata as md
import numpy  # the reference script needs it
sys.exit(0 if (md.version("mitsuba"), md.version("drjit")) == tuple(sys.argv[1:3]) else 1)
PY
}
make_venv() {
    rm -rf "$venv"
    python3 -m venv "$venv" >/dev/null 2>&1
}
if ! venv_ok; then
    echo "install-deps: creating $venv with mitsuba==$MITSUBA_VERSION drjit==$DRJIT_VERSION"
    if [ ! -x "$venv/bin/pip" ] && ! make_venv; then
        # Debian ships venv/ensurepip separately (python3.X-venv).
        pyver="$(python3 -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
        echo "install-deps: installing python${pyver}-venv from Debian"
        apt_install "python${pyver}-venv" || apt_install python3-venv
        make_venv || { echo "install-deps: python3 -m venv failed" >&2; exit 1; }
    fi
    "$venv/bin/python" -m pip install -q --disable-pip-version-check \
        "mitsuba==$MITSUBA_VERSION" "drjit==$DRJIT_VERSION" numpy
    venv_ok || { echo "install-deps: the Mitsuba venv at $venv is broken" >&2; exit 1; }
fi
echo "install-deps: mitsuba $MITSUBA_VERSION, drjit $DRJIT_VERSION in $venv"
