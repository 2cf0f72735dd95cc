#!/usr/bin/env bash
# Runs the built-in backend over the scenes of a mitsuba-data checkout
# (https://github.com/mitsuba-renderer/mitsuba-data: docs/scenes/*.xml and
# scenes/cbox/*.xml) and prints the tally: rendered (and, with --mitsuba,
# whether the brightness agrees with Mitsuba 3's own render within 3 %),
# refused by design (polarization, measured BSDFs, hair), refused (the
# type named), failing (a crash, a timeout, an error that is not a
# refusal) and, with --mitsuba, broken (Mitsuba 3 cannot load it either).
#
#   scripts/mitsuba-corpus.sh ~/mitsuba-data                # the tally only
#   scripts/mitsuba-corpus.sh ~/mitsuba-data --mitsuba      # + brightness
#
# Options:
#   --mitsuba          also render each rendered scene with Mitsuba 3 (the
#                      environment of `ppm-drive setup mitsuba`) through
#                      `ppm-drive reference` (the scene's integrator becomes
#                      `path` with its max_depth) and compare the means
#   --iterations N     built-in iterations per scene, each with one eye
#                      sample per pixel (--spp 1) [16]
#   --photons M        built-in photons per iteration [1000000]; fewer
#                      photons mean a larger default radius, and the
#                      radius bias shows in the brightness (matpreview's
#                      diffuse object: 0.955 at 8 x 200k, 0.981 at 16 x 1M)
#   --spp S            Mitsuba samples per pixel [16]
#   --timeout SEC      per render [600]
#   --out DIR          where images, logs and tally.tsv go [mitsuba-corpus]
#   --only REGEX       only the scenes whose path matches
#
# Scenes render at their own film size (most are 960x720), so the whole run
# takes a while: about 30 minutes on 2 cores without --mitsuba, 45 with.
# The files in DIR are only read.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//'; exit 2; }
[ $# -ge 1 ] || usage
case "$1" in -h|--help) usage ;; esac
data="$1"; shift
mitsuba=0 iterations=16 photons=1000000 spp=16 timeout=600 out=mitsuba-corpus only=.
while [ $# -gt 0 ]; do
    case "$1" in
        --mitsuba) mitsuba=1 ;;
        --iterations) iterations="$2"; shift ;;
        --photons) photons="$2"; shift ;;
        --spp) spp="$2"; shift ;;
        --timeout) timeout="$2"; shift ;;
        --out) out="$2"; shift ;;
        --only) only="$2"; shift ;;
        -h|--help) usage ;;
        *) echo "mitsuba-corpus: unknown option $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done
if [ ! -d "$data/docs/scenes" ]; then
    echo "mitsuba-corpus: $data/docs/scenes is not a folder: give the path of a mitsuba-data checkout" \
         "(git clone https://github.com/mitsuba-renderer/mitsuba-data)" >&2
    exit 2
fi
data="$(cd "$data" && pwd)"

if command -v cargo >/dev/null; then
    cargo build --manifest-path "$repo/Cargo.toml" --release --quiet
    bin="$repo/target/release/ppm-drive"
else
    bin="$(command -v ppm-drive)" || { echo "mitsuba-corpus: neither cargo nor ppm-drive found" >&2; exit 2; }
fi
mkdir -p "$out"
out="$(cd "$out" && pwd)"
tally="$out/tally.tsv"
printf 'scene\tverdict\tdetail\tbuiltin_s\tmean_ratio\n' > "$tally"

# Types refused by design: this renderer carries RGB, not Stokes vectors, and
# has no measured or hair BSDFs. The issue's target excludes these scenes.
by_design="'(pplastic|polarizer|measured_polarized|measured|hair|stokes)'"

# The first line of the built-in's error, with the type it names.
verdict_of() {
    local log="$1" first
    first="$(grep -m1 -E '^error: ' "$log" || true)"
    if [ -z "$first" ]; then
        echo "failing	$(tail -n 1 "$log" | cut -c1-160)"
    elif echo "$first" | grep -qE "$by_design"; then
        echo "by-design	$(echo "$first" | grep -oE "$by_design" | head -1)"
    elif echo "$first" | grep -qE "unsupported|not supported|unknown"; then
        echo "refused	$(echo "$first" | sed 's/^error: [^ ]*: //' | cut -c1-160)"
    else
        echo "failing	$(echo "$first" | sed 's/^error: //' | cut -c1-160)"
    fi
}

scenes=$( (ls "$data"/docs/scenes/*.xml; ls "$data"/scenes/cbox/*.xml) | grep -E "$only" )
for scene in $scenes; do
    rel="${scene#"$data"/}"
    name="$(echo "$rel" | tr '/' '_' | sed 's/\.xml$//')"
    log="$out/$name.builtin.log"
    t0=$(date +%s%N)
    set +e
    timeout "$timeout" "$bin" render "$scene" -n "$iterations" -m "$photons" --spp 1 --seed 1 \
        -o "$out/$name.builtin.exr" >"$log" 2>&1
    rc=$?
    set -e
    secs=$(awk -v a="$t0" -v b="$(date +%s%N)" 'BEGIN { print (b - a) / 1e9 }')
    ratio=""
    if [ $rc -eq 0 ]; then
        verdict="rendered	"
        if [ $mitsuba -eq 1 ]; then
            set +e
            timeout "$timeout" "$bin" reference "$scene" --spp "$spp" --seed 1 \
                -o "$out/$name.mitsuba.exr" >"$out/$name.mitsuba.log" 2>&1
            mrc=$?
            # Some scenes use $spp before the included file that declares
            # it; Mitsuba's documentation renderer always passes spp
            # (render_documentation_images.py), so do the same.
            if [ $mrc -ne 0 ] && grep -q 'undefined parameter: \$spp' "$out/$name.mitsuba.log"; then
                timeout "$timeout" "$bin" reference "$scene" -D spp="$spp" --spp "$spp" --seed 1 \
                    -o "$out/$name.mitsuba.exr" >"$out/$name.mitsuba.log" 2>&1
                mrc=$?
            fi
            set -e
            if [ $mrc -eq 0 ]; then
                ratio=$("$bin" compare "$out/$name.builtin.exr" "$out/$name.mitsuba.exr" \
                        | awk '$1 == "all" { print $4 }')
                if awk -v r="$ratio" 'BEGIN { exit !(r > 0.97 && r < 1.03) }'; then
                    verdict="agrees	"
                else
                    verdict="differs	"
                fi
            else
                verdict="rendered	mitsuba failed: $(grep -m1 -E '^error' "$out/$name.mitsuba.log" | cut -c1-120)"
            fi
        fi
    elif [ $rc -eq 124 ]; then
        verdict="failing	timeout after ${timeout}s"
    else
        verdict="$(verdict_of "$log")"
        # A scene Mitsuba cannot load either (e.g. a mesh path that only
        # resolves with a search path the docs renderer does not add).
        if [ $mitsuba -eq 1 ] && [ "${verdict%%	*}" = failing ] \
            && ! "$bin" reference "$scene" --spp 1 -o "$out/$name.mitsuba.exr" \
                >"$out/$name.mitsuba.log" 2>&1 \
            && grep -q "Mitsuba cannot load" "$out/$name.mitsuba.log"; then
            verdict="broken	Mitsuba cannot load it either: $(grep -m1 -oE 'not found|[^:]*$' "$out/$name.mitsuba.log" | head -1 | cut -c1-100)"
        fi
    fi
    printf '%s\t%s\t%.1f\t%s\n' "$rel" "$verdict" "$secs" "$ratio" | tee -a "$tally"
done

echo
echo "tally ($tally):"
awk -F'\t' 'NR > 1 { n[$2]++; total++ }
    END {
        design = n["by-design"] + 0
        ok = n["rendered"] + n["agrees"] + n["differs"]
        printf "  %d scenes: %d rendered", total, ok
        if (n["agrees"] + n["differs"] > 0)
            printf " (%d agree with Mitsuba 3 within 3 %%, %d differ)", n["agrees"], n["differs"]
        printf ", %d refused by design, %d refused, %d failing", design, n["refused"], n["failing"]
        printf ", %d that Mitsuba cannot load either\n", n["broken"]
        base = total - design - n["broken"]
        if (base > 0)
            printf "  rendered: %.0f %% of the %d scenes that load in Mitsuba and need no polarization, measured BSDF or hair\n",
                100 * ok / base, base
        if (n["agrees"] + n["differs"] > 0 && base > 0)
            printf "  agree with Mitsuba 3 within 3 %%: %.0f %% of them\n", 100 * n["agrees"] / base
    }' "$tally"
echo "  refusals by reason:"
awk -F'\t' 'NR > 1 && ($2 == "refused" || $2 == "failing" || $2 == "broken") { print "    " $2 ": " $3 }' "$tally" \
    | sed "s/ (supported:.*//" | sort | uniq -c | sort -rn
