#!/usr/bin/env bash
# Runs every cargo-fuzz target in fuzz/ for SECONDS each (default 30), with
# the seeds of fuzz/seeds/ and a corpus in fuzz/corpus/ (not tracked). Needs
# nightly Rust and cargo-fuzz (scripts/install-deps.sh installs cargo-fuzz).
# Fails when a target finds a crash (the input is in fuzz/artifacts/), or,
# under PPM_DRIVE_NO_SKIP=1, when nightly or cargo-fuzz is missing.
set -euo pipefail
seconds="${1:-30}"
cd "$(dirname "$0")/../fuzz"
if ! cargo +nightly --version >/dev/null 2>&1 || ! cargo +nightly fuzz --version >/dev/null 2>&1; then
    echo "fuzz: SKIPPED: needs nightly Rust and cargo-fuzz (cargo install cargo-fuzz)" >&2
    [ "${PPM_DRIVE_NO_SKIP:-0}" = 1 ] && exit 1
    exit 0
fi
for target in $(cargo +nightly fuzz list); do
    mkdir -p "corpus/$target"
    echo "fuzz: $target for ${seconds} s"
    cargo +nightly fuzz run "$target" "corpus/$target" "seeds/$target" -- \
        -max_total_time="$seconds" -rss_limit_mb=2048 -print_final_stats=1 2>&1 \
        | grep -E "^(Done|stat::number_of_executed_units|==[0-9]+== ERROR|SUMMARY|artifact_prefix)|Test unit written" || true
    if compgen -G "artifacts/$target/*" >/dev/null; then
        echo "fuzz: $target found a crash: $(ls artifacts/$target)" >&2
        exit 1
    fi
done
