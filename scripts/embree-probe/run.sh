#!/usr/bin/env bash
# Embree 3 (Debian's libembree-dev, rtcIntersect1) against the built-in
# renderer's 4-wide BVH: nearest hits per second on one thread for the same
# primitives and the same 2^20 rays (random origins in the scene's bounding
# sphere, random directions: what photon paths look like to the BVH), and
# whether both find the same nearest hit. Scenes: cornell-caustic,
# light-fixture, and cornell-caustic with its spheres as meshes of about 80k
# and 500k triangles (make-scenes.py).
#
#   apt-get install libembree-dev && scripts/embree-probe/run.sh
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
python3 "$here/make-scenes.py" "$dir"
gcc -O2 -o "$dir/probe" "$here/probe.c" -lembree3 -lm
scenes="cornell-caustic=$repo/examples/cornell-caustic/scene.xml"
scenes+=",light-fixture=$repo/examples/light-fixture/scene.xml"
scenes+=",cornell-80k=$dir/cornell-80k.xml,cornell-500k=$dir/cornell-500k.xml"
cd "$repo"
for round in 1 2; do
    EMBREE_OUT="$dir" EMBREE_SCENES="$scenes" cargo bench --quiet --bench embree_dump
    for s in cornell-caustic light-fixture cornell-80k cornell-500k; do
        "$dir/probe" "$dir" "$s"
    done
done
