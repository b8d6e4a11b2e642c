#!/usr/bin/env bash
# The whole test suite: formatting, lints, every test of the workspace, and the vcan suite on a
# real vcan0 (tests/vcan/run.sh: the host's if its kernel has vcan, else inside a small VM it
# sets up itself). Run from anywhere; `../shared/` (reference data) must sit beside the checkout.
# At the end (also after a failure) it prints the wall time of each stage.
#
# The test build is its own stage (`cargo test --no-run`), so that the table shows compiling
# apart from running; `cargo test` then only runs. Its per-crate timings are written to
# target/cargo-timings/cargo-timing.html. Clippy checks every target (with the vcan
# feature) without code generation: what it builds (metadata) cannot serve the test build, but
# the build scripts and proc macros it compiles are the test build's too.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -d ../shared/benchmark ]; then
  echo "error: ../shared/benchmark (reference data for the tests) is missing beside the checkout" >&2
  exit 1
fi

# Milliseconds since the epoch, and a duration in milliseconds as seconds with one decimal.
now_ms() { echo $(($(date +%s%N) / 1000000)); }
seconds() { printf '%d.%d' $(($1 / 1000)) $((($1 % 1000) / 100)); }

stage_names=()
stage_ms=()
current_stage=""
current_start=""
run_start=$(now_ms)

# Prints the table of the stages run so far; on a failure, names the stage that failed.
report() {
  local status=$?
  kill "${prepare_pid:-}" 2>/dev/null || true
  echo
  echo "== stage timings (wall)"
  local i
  for i in "${!stage_names[@]}"; do
    printf '  %-12s %8s s\n' "${stage_names[$i]}" "$(seconds "${stage_ms[$i]}")"
  done
  if [ -n "$current_stage" ]; then
    printf '  %-12s %8s s  FAILED\n' "$current_stage" \
      "$(seconds $(($(now_ms) - current_start)))"
  fi
  printf '  %-12s %8s s\n' "total" "$(seconds $(($(now_ms) - run_start)))"
  exit "$status"
}
trap report EXIT

# `stage NAME COMMAND…`: runs COMMAND as the stage NAME; a failure ends the run.
stage() {
  current_stage=$1
  shift
  echo "== $current_stage: $*"
  current_start=$(now_ms)
  "$@"
  stage_names+=("$current_stage")
  stage_ms+=($(($(now_ms) - current_start)))
  current_stage=""
}

# The vcan suite's bus (the VM: a download of Debian packages and an initramfs to build) is
# got ready in the background while the workspace builds; the vcan stage waits for it.
# The target folder is made here, before cargo, so cargo will not tag it: tag it as cargo does.
if [ ! -d target ]; then
  mkdir -p target
  printf 'Signature: 8a477f597d28d172789f06886806bc55\n# This file is a cache directory tag created by cargo.\n' \
    > target/CACHEDIR.TAG
fi
prepare_log=target/vcan-prepare.log
tests/vcan/run.sh --prepare > "$prepare_log" 2>&1 &
prepare_pid=$!
vcan_suite() {
  if ! wait "$prepare_pid"; then
    cat "$prepare_log" >&2
    echo "error: the vcan bus could not be prepared (log above, $prepare_log)" >&2
    return 1
  fi
  cat "$prepare_log"
  tests/vcan/run.sh
}

stage fmt cargo fmt --all -- --check
stage clippy cargo clippy --workspace --all-targets --locked --features fdid-e2e/vcan -- -D warnings
stage "test build" cargo test --workspace --locked --no-run --timings
stage "test run" cargo test --workspace --locked
stage "vcan suite" vcan_suite
