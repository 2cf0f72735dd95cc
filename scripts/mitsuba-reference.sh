#!/usr/bin/env bash
# Renders a Mitsuba 3 `path` reference image: a thin wrapper that runs
# `ppm-drive reference` (see `ppm-drive reference --help`) from this
# repository (built with cargo when needed), or the installed ppm-drive when
# there is no cargo. Every argument is passed on, e.g.
#
#   scripts/mitsuba-reference.sh examples/cornell-caustic/scene.xml \
#       -o tests/data/references/cornell-caustic.exr -D res=128 --spp 65536 --seed 1
#
# (the commands of tests/data/references/README.md). Two images are compared
# with `ppm-drive compare A.exr B.exr`.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in
    # The subcommands of the former scripts/mitsuba_reference.py.
    render) shift ;;
    compare)
        echo "mitsuba-reference: compare is now \`ppm-drive compare A.exr B.exr\`" >&2
        exit 2 ;;
esac
if command -v cargo >/dev/null; then
    exec cargo run --manifest-path "$repo/Cargo.toml" --release --quiet -- reference "$@"
fi
exec ppm-drive reference "$@"
