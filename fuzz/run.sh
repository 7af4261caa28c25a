#!/usr/bin/env bash
# The fuzz targets of issue #14 (fuzz/README.md).
#
#   fuzz/run.sh --ci [SECONDS]   each target for SECONDS (default 20), as CI runs them
#   fuzz/run.sh --runs [N]       each target for N inputs (default 1,000,000); prints the count
#   fuzz/run.sh ... TARGET...    only the targets named
#
# `--ci` builds the dev profile, which fuzz/Cargo.toml sets to opt-level 1: unoptimised, a
# world target ran one input a second. `--runs` builds the release profile with 16 codegen
# units (cargo-fuzz's default of 1 took over 20 minutes from clean here). Both keep debug
# assertions, overflow checks and AddressSanitizer.
#
# Every run: no panic, no allocation of 2 MiB or more (-malloc_limit_mb=2), at most 2 GiB
# resident (-rss_limit_mb), at most TIMEOUT_S seconds per input (-timeout, default 10), one
# process. Inputs start from the committed seeds (fuzz/seeds/<target>, written by
# `cargo run -p swell-server --example fuzz_seeds`) and the local corpus (fuzz/corpus/<target>,
# not committed). A failing input lands in fuzz/artifacts/<target>/; copy it into
# fuzz/regressions/<target>/ with the fix, and `cargo test -p swell-server` replays it.
set -euo pipefail
cd "$(dirname "$0")"

TARGETS=(frame client_message server_message link_message store_row world_toml)
mode="${1:-}"
case "$mode" in
  --ci) budget="${2:-20}" ;;
  --runs) budget="${2:-1000000}" ;;
  *) sed -n '2,18p' "$0" >&2; exit 2 ;;
esac
shift
[[ "${1:-}" =~ ^[0-9]+$ ]] && shift
[[ $# -gt 0 ]] && TARGETS=("$@")
[[ "$budget" =~ ^[0-9]+$ ]] || { echo "fuzz: $budget is not a whole number" >&2; exit 2; }

# cargo-fuzz builds with the nightly-only sanitizer flags; stable rustc takes them with this.
export RUSTC_BOOTSTRAP=1
# A panic's message names it; a backtrace would load the debug info, an allocation over the
# 2 MiB limit that hides the panic behind an out-of-memory report (replay the input with
# `cargo test -p swell-server --lib fuzz` from regressions/ for the backtrace).
export RUST_BACKTRACE=0
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
# One build of every target (they share the whole dependency graph); `cargo fuzz run` then
# finds them built.
if [[ "$mode" == --ci ]]; then build=(--dev); else build=(-O --codegen-units 16); fi
cargo fuzz build "${build[@]}"

limits=(-rss_limit_mb=2048 -malloc_limit_mb=2 -timeout="${TIMEOUT_S:-10}" -print_final_stats=1)
if [[ "$mode" == --ci ]]; then limits+=(-max_total_time="$budget"); else limits+=(-runs="$budget"); fi

mkdir -p logs
status=0
printf '%-16s %12s %10s %s\n' target inputs seconds result
for t in "${TARGETS[@]}"; do
  mkdir -p "corpus/$t" "artifacts/$t"
  log="logs/$t.log"
  start=$(date +%s)
  if cargo fuzz run "${build[@]}" "$t" "corpus/$t" "seeds/$t" -- "${limits[@]}" -artifact_prefix="artifacts/$t/" >"$log" 2>&1; then
    result=ok
  else
    result="FAILED (see fuzz/$log and fuzz/artifacts/$t/)"
    status=1
  fi
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
  printf '%-16s %12s %10s %s\n' "$t" "${runs:-?}" "$(($(date +%s) - start))" "$result"
done
exit "$status"
