#!/usr/bin/env bash
# The paper's Fig. 8 (kernels) on cornell-caustic: the same 32 iterations of
# 100k photons at 128x128 with each of the four density-estimation kernels
# of src/kernel.rs (box, a Gaussian of standard deviation r truncated at its
# support, Epanechnikov, biweight), with the same radii (the reference radius
# the backend picks), measured against the stored Mitsuba 3 reference.
# Writes docs/kernels/{box,gaussian,epanechnikov,biweight}.png and
# docs/kernels/README.md. About a minute on a 2-core machine.
#
#   scripts/kernels.sh
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
cargo build --release --quiet
bin="$repo/target/release/ppm-drive"
out=docs/kernels
mkdir -p "$out"
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
ref=tests/data/references/cornell-caustic.exr
{
    echo "# Kernels on cornell-caustic (paper Fig. 8)"
    echo
    echo "Made by \`scripts/kernels.sh\`: 32 iterations of 100k photons at 128x128, alpha 0.7,"
    echo "master seed 0, the same radii; errors against the stored Mitsuba 3 path reference"
    echo "(\`ppm-drive compare --mask-above 2\`: the lamp's own pixels left out)."
    echo
    echo "| kernel | image | relative MSE | RMSE | mean ratio |"
    echo "|---|---|---|---|---|"
} > "$out/README.md"
for k in box gaussian epanechnikov biweight; do
    "$bin" render examples/cornell-caustic/scene.xml -D res=128 --photons 1e5 -n 32 --kernel "$k" \
        -o "$scratch/$k.exr" --preview "$out/$k.png" --quiet
    j=$("$bin" compare "$scratch/$k.exr" "$ref" --mask-above 2 --format json)
    val() { echo "$j" | grep -m1 "\"$1\"" | sed 's/.*: *//; s/,$//'; }
    printf '| %s | ![%s](%s.png) | %.4e | %.4e | %.4f |\n' "$k" "$k" "$k" \
        "$(val rel_mse)" "$(val rmse)" "$(val mean_ratio)" >> "$out/README.md"
done
echo "kernels: wrote $out/README.md and the four PNGs"
