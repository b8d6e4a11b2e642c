#!/usr/bin/env bash
# tests/vcan/replay-timing.sh [SECONDS [alone]]: the timing error of `synth replay` at real time
# on a vcan0 inside the VM (or on the host's vcan0), with `fdid run` receiving (or, with
# `alone`, nothing else running): SECONDS (default 600, the issue's 10 minutes) of the thesis
# recording from 900 s on. Prints replay's report (mean,
# p99, max error, frames later than 1 ms) and the daemon's stop line. Not part of the test
# command (it takes SECONDS plus a minute); run it by hand after tests/vcan/run.sh has set up
# the VM and built the release binaries.
set -euo pipefail
seconds=${1:-600}
daemon=yes
[ "${2:-}" = alone ] && daemon=
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
target=${CARGO_TARGET_DIR:-$repo/target}
case "$target" in /*) ;; *) target=$repo/$target ;; esac
bin=$target/release
vm=$target/vcan-vm
for f in "$bin/fdid" "$bin/synth" "$vm/vmlinux"; do
  [ -e "$f" ] || { echo "error: $f is missing: run tests/vcan/run.sh first" >&2; exit 1; }
done
job=$(mktemp -d "$target/vcan-timing.XXXXXX")
trap 'rm -rf "$job"' EXIT
"$bin/synth" generate --quiet --scenario thesis --duration $((900 + seconds)) --out "$job/thesis.mcap"
cat > "$job/fdid.toml" <<EOF
[files]
dbc = "$repo/dbc/turbine.dbc"
model = "$repo/examples/turbine-ts-model.toml"
gains = "$repo/examples/turbine-gains.toml"

[alarms]
sigma = [21.094, 0.012211]

[log]
dir = "/tmp/fdid-log"

[bus]
interface = "vcan0"
EOF
start_daemon=""; stop_daemon=""
if [ -n "$daemon" ]; then
  start_daemon="\"$bin/fdid\" run --config \"$job/fdid.toml\" 2> \"$job/fdid.log\" & sleep 2"
  stop_daemon="kill -TERM \$!; wait; tail -1 \"$job/fdid.log\""
fi
cat > "$job/cmd" <<EOF
#!/bin/sh
$start_daemon
"$bin/synth" replay --input "$job/thesis.mcap" --iface vcan0 --from 900 --to $((900 + seconds)) \
  --quiet --report-json "$job/replay.json"
rc=\$?
$stop_daemon
cat "$job/replay.json"
exit \$rc
EOF
if ip link show vcan0 >/dev/null 2>&1; then
  (cd "$job" && sh ./cmd)
else
  VM_DIR=$vm VM_SMP=${VM_SMP:-2} VM_TIMEOUT=$((seconds + 300)) sh "$here/run-vm.sh" "$job" || rc=$?
  cat "$job/out.log"
  exit "${rc:-0}"
fi
