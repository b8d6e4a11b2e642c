#!/usr/bin/env bash
# tests/vcan/run.sh: the vcan suite. Builds the binaries under test (release), makes the
# recordings the tests replay, then runs the `vcan` test binary and `vcan-bench` on a real
# vcan0: the host's when its kernel offers vcan, otherwise inside the small VM of this folder
# (setup.sh fetches its Debian kernel, busybox and qemu on first use into target/vcan-vm).
#
# Never skips: it fails when neither a host vcan0 nor the VM can be had, when no test ran, or
# when a test failed. Prints how many vcan tests ran and their results.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
cd "$repo"
target=${CARGO_TARGET_DIR:-$repo/target}
case "$target" in /*) ;; *) target=$repo/$target ;; esac

echo "== vcan: building fdid, synth, can-echo, vcan-bench and the vcan tests (release)"
cargo build --release --locked -p fdid -p synth -p fdid-e2e --features fdid-e2e/vcan --bins
test_bin=$(cargo test --release --locked -p fdid-e2e --features vcan --test vcan --no-run \
  --message-format=json 2>/dev/null | python3 -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "vcan" and m.get("executable"):
        print(m["executable"])')
[ -x "$test_bin" ] || { echo "error: the vcan test binary was not built" >&2; exit 1; }
bin=$target/release

# The job folder: writable by the VM (shared at the same path), removed at the end.
mkdir -p "$target"
job=$(mktemp -d "$target/vcan-job.XXXXXX")
keep_job=${VCAN_KEEP_JOB:-}
cleanup() { if [ -z "$keep_job" ]; then rm -rf "$job"; fi; }
trap cleanup EXIT

echo "== vcan: recordings for the tests (synth generate, on the host)"
mkdir -p "$job/fixtures"
"$bin/synth" generate --quiet --scenario thesis --out "$job/fixtures/thesis.mcap"
"$bin/synth" generate --quiet --scenario fault-free --duration 120 \
  --out "$job/fixtures/steady.mcap" --candump "$job/fixtures/steady.log"

# Where: the host's vcan if the kernel has it (needs root and iproute2), else the VM. The VM's
# folder also holds can-utils (canplayer) from Debian; on the host it is installed if missing.
where=""
if command -v ip >/dev/null 2>&1; then
  if ip link show vcan0 >/dev/null 2>&1 \
    || { ip link add dev vcan0 type vcan 2>/dev/null && ip link set up vcan0; }; then
    where=host
  fi
fi
vm=$target/vcan-vm
if [ "$where" = host ]; then
  if ! command -v canplayer >/dev/null 2>&1; then
    echo "== vcan: installing can-utils (canplayer)"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends can-utils
  fi
  canplayer=$(command -v canplayer)
else
  if [ ! -f "$vm/vmlinux" ] || [ ! -f "$vm/initramfs.gz" ] || [ ! -x "$vm/root/usr/bin/canplayer" ] \
    || [ "$here/init" -nt "$vm/initramfs.gz" ] || [ "$here/setup.sh" -nt "$vm/initramfs.gz" ]; then
    echo "== vcan: the host kernel has no vcan; setting up the VM in $vm (Debian kernel, busybox, qemu)"
    rm -rf "$vm"
    sh "$here/setup.sh" "$vm"
  fi
  canplayer=$vm/root/usr/bin/canplayer
fi

cat > "$job/cmd" <<EOF
#!/bin/sh
export FDID_BIN=$bin/fdid SYNTH_BIN=$bin/synth CAN_ECHO_BIN=$bin/can-echo CANPLAYER_BIN=$canplayer
export VCAN_FIXTURES=$job/fixtures VCAN_IFACE=vcan0 RUST_BACKTRACE=1
echo "== vcan tests"
"$test_bin" --test-threads=1 --nocapture
rc=\$?
echo "== vcan bench"
"$bin/vcan-bench" || rc=\$?
exit \$rc
EOF
chmod +x "$job/cmd"

started=$(date +%s)
rc=0
if [ "$where" = host ]; then
  echo "== vcan: running on the host's vcan0"
  (cd "$job" && sh ./cmd) > "$job/out.log" 2>&1 || rc=$?
  place="the host's vcan0"
else
  echo "== vcan: running inside the VM (qemu TCG, Debian $(ls "$vm/root/lib/modules" | head -1))"
  VM_DIR=$vm VM_SMP=${VM_SMP:-2} VM_TIMEOUT=${VM_TIMEOUT:-1800} sh "$here/run-vm.sh" "$job" || rc=$?
  place="vcan0 inside the VM"
  [ -f "$job/boot.log" ] && sed 's/^/   /' "$job/boot.log"
fi
elapsed=$(( $(date +%s) - started ))
[ -f "$job/out.log" ] && cat "$job/out.log"

# The count of tests that ran, from libtest's summary line.
summary=$(grep -E '^test result: ' "$job/out.log" 2>/dev/null | head -1 || true)
passed=$(echo "$summary" | sed -n 's/.* \([0-9]*\) passed.*/\1/p')
failed=$(echo "$summary" | sed -n 's/.* \([0-9]*\) failed.*/\1/p')
passed=${passed:-0}; failed=${failed:-0}
ran=$(( passed + failed ))
echo "== vcan: $ran tests ran on $place in ${elapsed} s: $passed passed, $failed failed"
if [ "$rc" -ne 0 ] || [ "$ran" -eq 0 ] || [ "$failed" -ne 0 ]; then
  case $rc in
    98) echo "error: the VM booted but could not run the suite (see above)" >&2 ;;
    99) echo "error: the VM could not start or timed out (see above)" >&2 ;;
  esac
  echo "error: the vcan suite failed (exit $rc, $ran tests ran, $failed failed)" >&2
  keep_job=1
  echo "   its job folder is kept: $job" >&2
  exit 1
fi
