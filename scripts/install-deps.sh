#!/usr/bin/env bash
# Installs every external program the ppm-drive test suite can use, so that no
# test skips. Idempotent: installs only what is missing. Run as root (or with
# sudo) on Debian/Ubuntu.
#
#   python3   runs tests/fixtures/fake_renderer.py, the stand-in photon mapper
#             that the command-backend tests drive.
set -euo pipefail

need_apt=()
command -v python3 >/dev/null 2>&1 || need_apt+=(python3)

if [ ${#need_apt[@]} -gt 0 ]; then
    echo "install-deps: installing ${need_apt[*]} from Debian"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${need_apt[@]}"
fi
echo "install-deps: python3 $(python3 -c 'import sys; print(sys.version.split()[0])')"
