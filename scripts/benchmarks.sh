#!/usr/bin/env bash
# Regenerates BENCHMARKS.md and benchmarks/: error against time for the two
# example scenes, measured with `ppm-drive bench` against the stored Mitsuba 3
# path references (tests/data/references) at 128x128.
#
#   scripts/benchmarks.sh            # about 20 minutes on a 2-core machine
#   PPM_BENCH_TIME=5s scripts/benchmarks.sh   # a quick look (about 5 minutes)
#
# For each scene:
#   alpha     the built-in backend at alpha 0.3, 0.5, 2/3 and 0.7
#   photons   the built-in backend at 100k, 300k, 1M and 2M photons per
#             iteration (the examples' 4 eye samples per pixel per iteration)
#   backends  the built-in and mitsuba photon mappers, and Mitsuba 3's own
#             path tracer (mitsuba-path, 16 samples per pixel per pass) given
#             the same time: the unbiased method a user would otherwise pick
#   time-to-error  the built-in backend's eye samplers x --split-glass 0/2
#             x --boundary-rays 0/8 (at 1 eye sample per pixel per
#             iteration, as issue 14 found the examples) racing to the error
#             of Mitsuba 3's path at 1024 spp, --photons auto (photons and
#             eye samples) against fixed counts, 1, 2, 4 and 8 eye
#             samples per pixel per iteration, and the defaults against the
#             fixed 1M photons they replaced and against no emission samples
#             (5 seeds each)
#   povray    the POV-Ray backend at two photon counts, against POV-Ray's own
#             long run (64 iterations of 1M photons at a quarter of the
#             radius): its light transport differs from Mitsuba's
#   photon-pass  the photon pass as issue 14 found it (commit $BEFORE, built in
#             a temporary worktree) against this commit: `cargo bench`'s photon
#             paths per CPU-second, and CPU time to Mitsuba's 1024-spp error
#             with the same eye pass (sobol, --split-glass 2, no boundary rays,
#             which that commit lacks; 1 eye sample per pixel), 5 seeds
#             each, alternating
# and then cornell-caustic's convergence at three pixels (paper Fig. 4, 24 runs
# of 64 iterations) and the memoryless demonstration.
# Every bench runs each configuration for PPM_BENCH_TIME (default 20s) of wall
# time; errors are relative MSE, times CPU seconds of the whole process tree,
# pixels brighter than 2 in the reference (the lamps seen directly) left out.
# Needs POV-Ray and the Mitsuba environment (scripts/install-deps.sh).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
T="${PPM_BENCH_TIME:-20s}"
out=benchmarks
cargo build --release --quiet
bin="$repo/target/release/ppm-drive"
start=$(date +%s)
rm -rf "$out"
mkdir -p "$out/convergence"

# scene, POV-Ray radius
for spec in "cornell-caustic 0.03" "light-fixture 0.05"; do
    set -- $spec
    ex=$1 pov_r=$2
    xml="examples/$ex/scene.xml" ref="tests/data/references/$ex.exr"
    common=(-D res=128 --reference "$ref" --time "$T" --mask-above 2)
    echo "== $ex"
    "$bin" bench "$xml" "${common[@]}" --alpha 0.3,0.5,0.6667,0.7 --out "$out/$ex/alpha"
    "$bin" bench "$xml" "${common[@]}" --photons 1e5,3e5,1e6,2e6 --out "$out/$ex/photons"
    "$bin" bench "$xml" "${common[@]}" --backend builtin,mitsuba,mitsuba-path:spp=16 \
        --out "$out/$ex/backends"
    pov="examples/$ex/scene.pov"
    pov_ref="$out/$ex/povray-reference.exr"
    r_ref=$(awk -v r="$pov_r" 'BEGIN { print r / 4 }')
    # The per-point photon cap a little over what is stored (about 1.4
    # photons per photon asked): a larger cap costs POV-Ray time.
    "$bin" render "$pov" --backend povray --size 128x128 --radius "$r_ref" --photons 1e6 \
        -D PPM_GatherMax=2500000 -n 64 -o "$pov_ref" --quiet
    "$bin" bench "$pov" --backend povray --size 128x128 --radius "$pov_r" --reference "$pov_ref" \
        -D PPM_GatherMax=1000000 --time "$T" --mask-above 2 --photons 1e5,4e5 --out "$out/$ex/povray"
done

# CPU seconds at the first iteration of a bench's CSV ($1) at or below the
# level $2, or '-' if none reaches it.
time_to_level() {
    awk -F, -v level="$2" '
        NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
        t == "" && $(col["rel_mse"]) + 0 <= level + 0 { t = $(col["cpu_seconds"]) }
        END { print (t == "" ? "-" : t) }' "$1"
}

# Time to Mitsuba's error: the relative MSE of Mitsuba 3's own path tracer at
# 1024 spp (against the 65536-spp reference) is the level; the built-in
# backend's eye samplers, --split-glass and --boundary-rays values (without
# emission samples, which came later) race to it, and then (with the
# defaults) --photons auto and two fixed counts.
for ex in cornell-caustic light-fixture; do
    xml="examples/$ex/scene.xml" ref="tests/data/references/$ex.exr"
    d="$out/$ex/time-to-error"
    mkdir -p "$d"
    "$bin" reference "$xml" -D res=128 --spp 1024 --seed 7 -o "$d/mitsuba-1024spp.exr" \
        2> "$d/mitsuba-1024spp.log"
    level=$("$bin" compare "$d/mitsuba-1024spp.exr" "$ref" --mask-above 2 | awk '$1 == "all" { print $3 }')
    mcpu=$(grep -oE '[0-9.]+ s CPU' "$d/mitsuba-1024spp.log" | head -1 | cut -d' ' -f1)
    echo "$level $mcpu" > "$d/mitsuba-1024spp.txt"
    "$bin" bench "$xml" -D res=128 -D spp=1 --reference "$ref" --time "$T" --mask-above 2 --photons 250000 \
        --samplers independent,sobol --splits 0,2 --boundaries 0,8 --emission-samples 0 \
        --levels "$level" --out "$d"
    "$bin" bench "$xml" -D res=128 --reference "$ref" --time "$T" --mask-above 2 \
        --photons 250000,1000000,auto --levels "$level" --out "$d/photons"
    "$bin" bench "$xml" -D res=128 --reference "$ref" --time "$T" --mask-above 2 --photons 250000 \
        --backend builtin:spp=1,builtin:spp=2,builtin:spp=4,builtin:spp=8 --levels "$level" \
        --out "$d/eye-samples"
    # The defaults (1M photons per 256x256 pixels, so 250k here; 3 emission
    # samples) against the fixed 1M photons they replaced and against no
    # emission samples: master seeds 0-4, alternating, 10 iterations.
    for seed in 0 1 2 3 4; do
        for m in default 1000000 emission0; do
            case $m in
                default) extra=() ;;
                emission0) extra=(--emission-samples 0) ;;
                *) extra=(--photons "$m") ;;
            esac
            run="$d/defaults/$m-seed$seed"
            "$bin" bench "$xml" -D res=128 --reference "$ref" -n 10 --seed "$seed" --mask-above 2 \
                "${extra[@]}" --levels "$level" --out "$run" > /dev/null
            echo "$m $seed $(time_to_level "$run/bench.csv" "$level")" >> "$d/defaults.txt"
            rm -f "$run/error-vs-time.png"
        done
    done
done

# The photon pass before and after issue 14's Sec. 4: the commit before its
# first step, built in a temporary worktree, against this one. The same eye
# pass on both (that commit has no --boundary-rays), so the difference is the
# photon pass (and the sampling warps' sine and cosine).
BEFORE=b867480
old="$(mktemp -d)"
trap 'git -C "$repo" worktree remove --force "$old/src" 2>/dev/null || true; rm -rf "$old"' EXIT
git worktree add --quiet --detach "$old/src" "$BEFORE"
(cd "$old/src" && CARGO_TARGET_DIR="$old/target" cargo build --release --quiet)
# The bench binary each build made, from cargo's own "Executable" line
# (relative to the build's directory unless its target directory is elsewhere).
bench_binary() {
    local b
    b=$(cargo bench --bench builtin --no-run 2>&1 | sed -n 's/.*Executable .*(\(.*\))$/\1/p')
    case "$b" in /*) echo "$b" ;; *) echo "$PWD/$b" ;; esac
}
oldbench=$(cd "$old/src" && CARGO_TARGET_DIR="$old/target" bench_binary)
newbench=$(bench_binary)
d="$out/photon-pass"
mkdir -p "$d"
echo "== photon pass: $BEFORE against $(git rev-parse --short HEAD)"
# Alternating runs, cornell-caustic and light-fixture at 512x512, 1M photons.
for round in 1 2 3; do
    for which in before after; do
        b=$newbench; [ "$which" = before ] && b=$oldbench
        PPM_BENCH_SCENES=cornell-caustic,light-fixture PPM_BENCH_MODES=global PPM_BENCH_RAY_RATE=0 \
            "$b" | awk -v w="$which" -v r="$round" '
                / \(r1 = / { scene = $1; sub(":", "", scene) }
                /photon paths per CPU-second/ { print scene, w, r, $5 }' >> "$d/throughput.txt"
    done
done
# Time to the level: 5 runs of each build (master seeds 0-4), alternating, so
# that a change in the machine's load falls on both; 10 s each reaches it.
for ex in cornell-caustic light-fixture; do
    xml="examples/$ex/scene.xml" ref="tests/data/references/$ex.exr"
    read -r level _ < "$out/$ex/time-to-error/mitsuba-1024spp.txt"
    for seed in 0 1 2 3 4; do
        for which in before after; do
            if [ "$which" = before ]; then b="$old/target/release/ppm-drive" extra=(); else
                b="$bin" extra=(--boundaries 0); fi
            run="$d/$ex-$which-seed$seed"
            "$b" bench "$xml" -D res=128 -D spp=1 --reference "$ref" --time 10s --seed "$seed" --mask-above 2 \
                --photons 250000 --samplers sobol --splits 2 "${extra[@]}" --levels "$level" \
                --out "$run" > /dev/null
            echo "$ex $which $seed $(time_to_level "$run/bench.csv" "$level")" >> "$d/time-to-error.txt"
            rm -f "$run/error-vs-time.png"
        done
    done
done

# Paper Fig. 4 on a real scene: the variance and expected error of the
# average at three pixels of cornell-caustic (the caustic under the glass,
# the back wall, the floor) over 24 independent runs of 64 iterations, with
# the paper's i.i.d. iterations (independent eye samples, no splitting:
# the stratified default makes Eqs. 13 and 18 bounds, not predictions).
echo "== convergence"
"$bin" convergence examples/cornell-caustic/scene.xml -D res=128 -D spp=1 --photons 1e5 --runs 24 -n 64 \
    --sampler independent --split-glass 0 --boundary-rays 0 \
    --pixel 93,113 --pixel 64,60 --pixel 30,120 --reference tests/data/references/cornell-caustic.exr \
    --out "$out/convergence" > "$out/convergence/slopes.txt" 2> "$out/convergence.log" \
    || { cat "$out/convergence.log"; exit 1; }
# The memoryless demonstration.
"$bin" demo memoryless examples/cornell-caustic/scene.xml -D res=64 --photons 1e5 -n 16 \
    --out "$out/demo-memoryless"

# BENCHMARKS.md: the machine, then each summary with its plot.
# An awk function: the median of a space-separated list of numbers.
median_awk='function median(list,   n, v, i, j, x) {
    n = split(list, v, " ")
    for (i = 2; i <= n; i++) for (j = i; j > 1 && v[j - 1] + 0 > v[j] + 0; j--) {
        x = v[j]; v[j] = v[j - 1]; v[j - 1] = x }
    return n % 2 ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2 }'
took=$(( $(date +%s) - start ))
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//')
{
    echo "# Benchmarks: error against time"
    echo
    echo "Generated by \`scripts/benchmarks.sh\` (PPM_BENCH_TIME=$T per configuration; this run took"
    echo "$((took / 60)) min $((took % 60)) s) on $(date -u +%Y-%m-%d), commit $(git rev-parse --short HEAD),"
    echo "$("$bin" --version). Machine: $(nproc) cores ($cpu), shared with other jobs, so compare"
    echo "ratios within a table rather than absolute times. Errors are relative MSE (mean of"
    echo "(a - b)^2 / (b^2 + 0.01)) of the average against the stored Mitsuba 3 \`path\` references"
    echo "(65536 spp, tests/data/references) after each iteration; times are CPU seconds of the"
    echo "whole process tree; pixels brighter than 2 in the reference (the lamps seen directly)"
    echo "are left out. Each configuration ran once (\`--runs 1\`): the curves are one sample each."
    echo
    echo "## Time to Mitsuba 3's error at 1024 spp"
    echo
    echo "The level is the relative MSE of Mitsuba 3's \`path\` at 1024 spp (one render, \`ppm-drive"
    echo "reference --spp 1024\`) against the 65536-spp reference; the built-in backend at 250k photons"
    echo "and 1 eye sample per pixel per iteration (as issue 14 found the examples) with each eye"
    echo "sampler, \`--split-glass\` 0 or 2 and \`--boundary-rays\` 0 or 8 races to it (\`independent"
    echo "split=0 boundary=0\` is the paper's method as it stands, \`sobol split=2 boundary=8\` today's"
    echo "defaults but for the eye samples and the emission samples, off here); then, with the"
    echo "defaults, \`--photons auto\` (which also"
    echo "chooses the eye samples per pixel; its pilot's time included) against 250k and 1M photons per"
    echo "iteration (250k is the default at 128x128 since 2026-12-25, 1M before), and 1, 2, 4 and 8 eye"
    echo "samples per pixel per iteration (\`--spp\`; the examples ask for 4 since 2026-12-25, 1 before)"
    echo "at 250k photons."
    for ex in cornell-caustic light-fixture; do
        d="$out/$ex/time-to-error"
        read -r level mcpu < "$d/mitsuba-1024spp.txt"
        echo
        echo "### $ex: Mitsuba path, 1024 spp: relative MSE $level in $mcpu CPU s"
        echo
        echo "![$ex time to error]($d/error-vs-time.png)"
        echo
        tail -n +2 "$d/summary.md" | sed 's/^## /#### /'
        echo
        echo "#### $ex: --photons auto"
        echo
        tail -n +2 "$d/photons/summary.md" | sed 's/^## /##### /'
        echo
        echo "#### $ex: eye samples per pixel per iteration (the scene's spp, defaults otherwise)"
        echo
        echo "![$ex eye samples]($d/eye-samples/error-vs-time.png)"
        echo
        tail -n +2 "$d/eye-samples/summary.md" | sed 's/^## /##### /'
        echo
        echo "#### $ex: the defaults against 1M photons and against no emission samples, master seeds 0-4"
        echo
        echo "CPU seconds to the level with the defaults (the default count is 1M per 256x256 pixels, so"
        echo "250k here; 3 emission samples), with \`--photons 1000000\` (the fixed default before"
        echo "2026-12-25) and with \`--emission-samples 0\` (none, as before 2026-12-25's fifth run); 10"
        echo "iterations each, the three alternating:"
        echo
        echo "| configuration | seeds 0-4 | median | median / Mitsuba's CPU s |"
        echo "|---|---|---|---|"
        awk -v mcpu="$mcpu" "$median_awk"'
            { t[$1] = t[$1] " " $3 }
            END { for (c in t) { ok = (t[c] !~ /-/); md = ok ? median(t[c]) : 0
                  label = (c == "default" ? "defaults (250000 photons)" : \
                      c == "emission0" ? "--emission-samples 0" : "--photons " c)
                  printf "| %s |%s | %s | %s |\n", label, t[c],
                      ok ? sprintf("%.3f", md) : "-", ok ? sprintf("%.3f", md / mcpu) : "-" } }' \
            "$d/defaults.txt" | sort -r
    done
    for ex in cornell-caustic light-fixture; do
        for study in alpha photons backends povray; do
            d="$out/$ex/$study"
            echo
            echo "## $ex: $study"
            echo
            echo "![$ex $study]($d/error-vs-time.png)"
            echo
            # The summary without its title line, its headings one level down.
            tail -n +2 "$d/summary.md" | sed 's/^## /### /'
        done
    done
    echo
    echo "## The photon pass before and after (issue 14, Sec. 4)"
    echo
    echo "Commit $BEFORE (the photon pass as issue 14 found it), built in a temporary worktree,"
    echo "against this commit. Photon paths per CPU-second: \`cargo bench --bench builtin\`, 512x512,"
    echo "1M photons per iteration, 4 iterations, $(nproc) threads, the two builds alternating."
    echo
    echo "| scene | round | before | after | after / before |"
    echo "|---|---|---|---|---|"
    awk '{ v[$1 " " $3 " " $2] = $4; k[$1 " " $3] = 1 }
         END { for (s in k) { split(s, p, " "); b = v[s " before"]; a = v[s " after"];
               printf "| %s | %s | %.0f | %.0f | %.2f |\n", p[1], p[2], b, a, a / b } }' \
        "$out/photon-pass/throughput.txt" | sort
    echo
    echo "CPU seconds to Mitsuba 3 path's 1024-spp error (the levels above) with the same eye pass"
    echo "on both (\`--sampler sobol --split-glass 2\`, no boundary rays, 250k photons and 1 eye sample"
    echo "per pixel per iteration, 128x128), master seeds 0 to 4, the two builds alternating; the ratio of the medians:"
    echo
    echo "| scene | before, seeds 0-4 | after, seeds 0-4 | median before / median after |"
    echo "|---|---|---|---|"
    awk "$median_awk"'
         { t[$1 " " $2] = t[$1 " " $2] " " $4; k[$1] = 1 }
         END { for (s in k) { b = t[s " before"]; a = t[s " after"];
               ok = (b !~ /-/ && a !~ /-/)
               printf "| %s |%s |%s | %s |\n", s, b, a, ok ? sprintf("%.2fx", median(b) / median(a)) : "-" } }' \
        "$out/photon-pass/time-to-error.txt" | sort
    echo
    echo "## Convergence at three pixels (paper Fig. 4)"
    echo
    echo "cornell-caustic at 128x128, 100k photons and 1 eye sample per pixel per iteration, alpha 0.7, 24 independent runs of"
    echo "64 iterations, 3x3 windows (\`ppm-drive convergence --sampler independent --split-glass 0 --boundary-rays 0\`,"
    echo "the paper's i.i.d. iterations). Dashed: Eqs. 13 and 18 anchored"
    echo "at n = 1. A '-' slope: the expected error changes sign within the fitted range, i.e."
    echo "the bias there is below the noise of the mean over the runs."
    echo
    echo "![convergence]($out/convergence/convergence.png)"
    echo
    echo '```'
    cat "$out/convergence/slopes.txt"
    echo '```'
    echo
    echo "## The memoryless demonstration"
    echo
    tail -n +2 "$out/demo-memoryless/memoryless.md" | sed 's/^## /### /' \
        | sed -e "s|](radius.png)|]($out/demo-memoryless/radius.png)|" \
              -e "s|](average.png)|]($out/demo-memoryless/average.png)|"
} > BENCHMARKS.md
echo "benchmarks: wrote BENCHMARKS.md and $out/ in $took s"
