#!/usr/bin/env bash
# Run every cargo-fuzz target (fuzz/fuzz_targets/) for SECONDS each (default 30).
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]
# New inputs go to fuzz/corpus/TARGET (not committed); the committed seeds are
# fuzz/seeds/TARGET; crashes land in fuzz/artifacts/TARGET. Exit status 1 if
# any target found a crash or a leak.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
seconds=${1:-30}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(config_files mcap_frames image_detect control_step)
fi
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
# cargo-fuzz needs nightly flags (-Z sanitizer); the machine has one stable
# toolchain, which accepts them with RUSTC_BOOTSTRAP=1.
export RUSTC_BOOTSTRAP=1
status=0
for t in "${targets[@]}"; do
    mkdir -p "corpus/$t"
    log="corpus/$t.log"
    # Recordings come from other machines: no input may make the reader
    # allocate more than this at once (a message claiming a 4 GB image).
    limits=(-rss_limit_mb=4096)
    [ "$t" = mcap_frames ] && limits=(-rss_limit_mb=1024 -malloc_limit_mb=512)
    echo "fuzz: $t for ${seconds}s (log: fuzz/$log)"
    if cargo fuzz run -O "$t" "corpus/$t" "seeds/$t" -- \
        -max_total_time="$seconds" "${limits[@]}" -print_final_stats=1 >"$log" 2>&1; then
        grep -E "^stat::number_of_executed_units|Done [0-9]+ runs" "$log" | sed "s/^/  $t: /"
    else
        status=1
        echo "  $t: FAILED, see fuzz/$log and fuzz/artifacts/$t"
        grep -E "ERROR|panicked|SUMMARY" "$log" | head -5 | sed "s/^/  /"
    fi
done
exit $status
