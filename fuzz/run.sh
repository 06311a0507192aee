#!/usr/bin/env bash
# Runs every fuzz target for SECONDS each (default 120) on the stable toolchain
# (RUSTC_BOOTSTRAP=1 lets cargo-fuzz use the sanitizer flags), from the committed seeds/ (new inputs go to the ignored corpus/).
# Crashes land in artifacts/TARGET/; copy each into crates/depthray/tests/fuzz_regressions/
# and the regression test replays it.
set -euo pipefail
cd "$(dirname "$0")"
secs="${1:-120}"
export RUSTC_BOOTSTRAP=1
for t in load_off load_ply load_obj load_stl load_gz load_render; do
  mkdir -p "corpus/$t"
  cargo fuzz run -O "$t" "corpus/$t" "seeds/$t" -- -max_total_time="$secs" -max_len=4096 -timeout=10 -rss_limit_mb=2048 2>&1 \
    | grep -E "^#[0-9]+.*(DONE|pulse)|Done|ERROR|panicked|SUMMARY" | tail -3
done
