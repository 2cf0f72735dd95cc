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
#   povray-examples  POV-Ray's example scenes (/usr/share/doc/povray/examples):
#                  tests/povray_wrap.rs wraps six of them with povray-wrap.
#   python3-venv   (Debian, only if python3 has no venv module) for the
#                  Mitsuba environment.
#   libatomic1     runtime library the mitsuba/drjit wheels link against.
#   libllvm19      the LLVM shared library that Mitsuba 3's vectorised
#                  `llvm_ad_rgb` variant JIT-compiles with. Older LLVMs (14,
#                  15) abort with "LLVM ERROR: Cannot select ... fminimum".
#                  ppm-drive finds it and hands it to Dr.Jit as
#                  DRJIT_LIBLLVM_PATH.
#   slurmctld slurmd slurm-client munge
#                  Slurm 22.05 and munge (Debian 12): tests/slurm.rs starts a
#                  real one-node cluster with scripts/slurm-test-cluster.sh
#                  (as root) to run `ppm-drive slurm` job arrays.
#   parallel       GNU parallel, for the README's no-scheduler recipe.
#   cargo-fuzz    from crates.io, for the fuzz targets in fuzz/ (needs the
#                  nightly toolchain that this machine kind has).
#   the Mitsuba environment
#                  `ppm-drive setup mitsuba` (built here with cargo): a Python
#                  virtual environment with the pinned Mitsuba 3 and Dr.Jit
#                  of adapters/mitsuba/requirements.txt, in
#                  $PPM_DRIVE_MITSUBA_VENV or ~/.local/share/ppm-drive/mitsuba-venv;
#                  used by `--backend mitsuba`, tests/mitsuba.rs and
#                  `ppm-drive reference`.
#
# Environment: PPM_DRIVE_SKIP_MITSUBA=1 skips libllvm19 and the venv.
set -euo pipefail

LLVM_PKG=libllvm19

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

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
[ -d /usr/share/doc/povray/examples ] || need_apt+=(povray-examples)
for prog in sbatch:slurm-client slurmctld:slurmctld slurmd:slurmd munged:munge parallel:parallel; do
    command -v "${prog%%:*}" >/dev/null 2>&1 || need_apt+=("${prog#*:}")
done

if [ ${#need_apt[@]} -gt 0 ]; then
    echo "install-deps: installing ${need_apt[*]} from Debian"
    apt_install "${need_apt[@]}"
fi
echo "install-deps: python3 $(python3 -c 'import sys; print(sys.version.split()[0])')"
echo "install-deps: $(HOME= povray --version 2>&1 | grep -m1 '^POV-Ray')"
echo "install-deps: $(slurmd -V 2>&1 | head -n1), $(munged --version 2>&1 | head -n1)"

# --- cargo-fuzz (the fuzz targets of scripts/fuzz.sh; needs nightly Rust) ------
if cargo +nightly --version >/dev/null 2>&1; then
    if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
        echo "install-deps: installing cargo-fuzz from crates.io"
        cargo install --quiet --locked cargo-fuzz
    fi
    echo "install-deps: $(cargo +nightly fuzz --version)"
else
    echo "install-deps: no nightly Rust toolchain; the fuzz targets cannot run"
fi

# --- Mitsuba 3 ----------------------------------------------------------------
if [ "${PPM_DRIVE_SKIP_MITSUBA:-0}" = 1 ]; then
    echo "install-deps: PPM_DRIVE_SKIP_MITSUBA=1, skipping $LLVM_PKG and Mitsuba"
    exit 0
fi

# Debian packages: libllvm19 (Debian 12 main has 1:19.1.7-3~deb12u1),
# libatomic1, which the mitsuba/drjit wheels link against and which a minimal
# Debian image lacks, and python3's venv module if it is missing.
if command -v dpkg-query >/dev/null 2>&1; then
    need_deb=()
    for pkg in "$LLVM_PKG" libatomic1; do
        have_deb "$pkg" || need_deb+=("$pkg")
    done
    if ! python3 -c 'import ensurepip, venv' >/dev/null 2>&1; then
        need_deb+=("python$(python3 -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')-venv")
    fi
    if [ ${#need_deb[@]} -gt 0 ]; then
        echo "install-deps: installing ${need_deb[*]} from Debian"
        apt_install "${need_deb[@]}"
    fi
    llvm_so="$(dpkg -L "$LLVM_PKG" | grep -E '/libLLVM\.so\.19(\.[0-9]+)*$' | head -n1 || true)"
    echo "install-deps: $LLVM_PKG ${llvm_so:-(library not found)}"
else
    echo "install-deps: not a Debian system; install LLVM 19 yourself and set DRJIT_LIBLLVM_PATH"
fi

# The environment itself, made the way users make it. Quick when it is current.
echo "install-deps: building ppm-drive for \`ppm-drive setup mitsuba\`"
(cd "$repo" && cargo build --release --quiet)
"$repo/target/release/ppm-drive" setup mitsuba
