#!/usr/bin/env bash
# tests/vcan/run.sh: the vcan suite. Builds the binaries under test (VCAN_PROFILE, dev by
# default: the test build's), makes the
# recordings the tests replay, then runs the `vcan` test binary and `vcan-bench` on a real
# vcan0: the host's when its kernel offers vcan, otherwise inside the small VM of this folder
# (setup.sh fetches its Debian kernel, busybox and qemu on first use into target/vcan-vm).
#
# Never skips: it fails when neither a host vcan0 nor the VM can be had, when the VM cannot
# see a checkout under /tmp, when no test ran, or when a test failed. Prints how many vcan
# tests ran and their results. The bench reports its figures and does not fail the suite.
#
# The slowness factor: `vcan-probe` (a fixed piece of the simulator, pure CPU) is timed where
# the tests run, against REFERENCE_PROBE_MS, its time inside the VM on this machine kind on a
# day of normal speed. The tests pace their loaded senders and the replay, and stretch their
# timeouts, by that factor (VCAN_SLOWNESS, at least 1), so that what they check does not
# depend on how fast the emulated CPU runs that day.
#
# `run.sh --prepare` only gets the bus ready (the host's vcan0, or the VM set up in
# target/vcan-vm) and exits: tests/run-all.sh runs it in the background while it builds.
#
# VCAN_BENCH=0 leaves the bench out (its figures mean nothing on a machine slowed on purpose).
#
# VCAN_FILTER=NAME runs only the vcan tests whose name contains NAME (while working on one);
# the suite as CI runs it sets none.
#
# VCAN_HOGS=N (default 0) runs N busy loops on the host beside the VM, to slow it down on
# purpose (with 2 cores, 4 hogs beside qemu's 2 vCPU threads leave it about a third of them).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
cd "$repo"
target=${CARGO_TARGET_DIR:-$repo/target}
case "$target" in /*) ;; *) target=$repo/$target ;; esac

# vcan-probe's median inside the VM on a day of normal speed [ms]. On 2026-12-19 the VM
# measured 209.5 ms on a quiet machine (host 6.5 ms) and 383–2335 ms beside builds, with the
# release build. The dev build's probe took 9.8 ms on the host against 7.2–9.4 ms for the
# release build's (2026-12-20): against this reference it errs on the slow side, pacing the
# tests a little more cautiously. Set it again when the probe or the VM changes.
REFERENCE_PROBE_MS=${VCAN_REFERENCE_PROBE_MS:-210}
hogs=${VCAN_HOGS:-0}
bench=${VCAN_BENCH:-1}
filter=${VCAN_FILTER:-}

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

if [ "${1:-}" = --prepare ]; then
  if [ "$where" = host ]; then echo "== vcan: the host's vcan0 is ready"; else echo "== vcan: the VM is ready in $vm"; fi
  exit 0
fi

# The profile: `dev` by default, the test build's own; VCAN_PROFILE=release for the figures of a
# release build. The binaries are built as `cargo test --no-run` builds them (for the tests that
# run them), with every dependency's features as the test build resolved them (dev-dependencies
# included): after tests/run-all.sh's test build only the vcan feature's crates are compiled.
# (`cargo build --bins` would resolve other features and rebuild most dependencies.)
profile=${VCAN_PROFILE:-dev}
case "$profile" in
  dev) profile_dir=debug; profile_args=() ;;   # `cargo test` builds in `test`, which is dev's
  release) profile_dir=release; profile_args=(--release) ;;
  *) echo "error: VCAN_PROFILE must be dev or release, not '$profile'" >&2; exit 1 ;;
esac
echo "== vcan: building fdid, synth, can-echo, vcan-bench, vcan-probe and the vcan tests ($profile profile)"
build_log=$(cargo test "${profile_args[@]}" --locked --workspace --features fdid-e2e/vcan --no-run \
  --message-format=json-render-diagnostics) || { echo "error: the vcan build failed" >&2; exit 1; }
test_bin=$(echo "$build_log" | python3 -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "vcan" and m.get("executable"):
        print(m["executable"])')
[ -x "$test_bin" ] || { echo "error: the vcan test binary was not built" >&2; exit 1; }
bin=$target/$profile_dir
for b in fdid synth can-echo vcan-bench vcan-probe; do
  [ -x "$bin/$b" ] || { echo "error: $bin/$b was not built" >&2; exit 1; }
done

# The job folder: writable by the VM (shared at the same path), removed at the end.
mkdir -p "$target"
job=$(mktemp -d "$target/vcan-job.XXXXXX")
keep_job=${VCAN_KEEP_JOB:-}
hog_pids=""
stop_hogs() { for p in $hog_pids; do kill "$p" 2>/dev/null || true; done; hog_pids=""; }
cleanup() { stop_hogs; if [ -z "$keep_job" ]; then rm -rf "$job"; fi; }
trap cleanup EXIT

echo "== vcan: recordings for the tests (synth generate, on the host)"
mkdir -p "$job/fixtures"
"$bin/synth" generate --quiet --scenario thesis --out "$job/fixtures/thesis.mcap"
"$bin/synth" generate --quiet --scenario "$here/diagnosis.toml" --out "$job/fixtures/diagnosis.mcap"
"$bin/synth" generate --quiet --scenario fault-free --duration 120 \
  --out "$job/fixtures/steady.mcap" --candump "$job/fixtures/steady.log"

# Folders that the VM's chroot must still see when they live under /tmp or /run (which it
# mounts afresh): the checkout, its target folder and ../shared beside it.
keep=$repo,$target
if [ -d "$repo/../shared" ]; then keep="$keep,$(cd "$repo/../shared" && pwd)"; fi

if [ "$where" != host ]; then
  # The VM must show a checkout under /tmp, though it mounts a fresh tmpfs over /tmp: a folder
  # there with a marker and a job, run in the VM as the suite's job will be.
  check=$(mktemp -d /tmp/fdid-vcan-check.XXXXXX)
  mkdir -p "$check/checkout/target/job"
  echo "marker $check" > "$check/checkout/marker"
  {
    echo '#!/bin/sh'
    echo "[ \"\$(cat $check/checkout/marker)\" = \"marker $check\" ] || exit 1"
    echo "touch /tmp/writable && echo ok > $check/checkout/target/job/seen"
  } > "$check/checkout/target/job/cmd"
  check_rc=0
  VM_DIR=$vm VM_SMP=1 VM_TIMEOUT=120 VM_KEEP=$check/checkout \
    sh "$here/run-vm.sh" "$check/checkout/target/job" >/dev/null 2>&1 || check_rc=$?
  if [ "$check_rc" -ne 0 ] || [ "$(cat "$check/checkout/target/job/seen" 2>/dev/null)" != ok ]; then
    echo "error: the VM does not see a checkout under /tmp (exit $check_rc); its folder: $check" >&2
    cat "$check/checkout/target/job/console.log" >&2 2>/dev/null || true
    exit 1
  fi
  rm -rf "$check"
  echo "== vcan: the VM sees a checkout under /tmp: ok"
fi

host_probe_ms=$("$bin/vcan-probe")
echo "== vcan: vcan-probe on the host: $host_probe_ms ms"

cat > "$job/cmd" <<EOF
#!/bin/sh
export FDID_BIN=$bin/fdid SYNTH_BIN=$bin/synth CAN_ECHO_BIN=$bin/can-echo CANPLAYER_BIN=$canplayer
export VCAN_FIXTURES=$job/fixtures VCAN_IFACE=vcan0 RUST_BACKTRACE=1
probe_ms=\$("$bin/vcan-probe") || exit 1
VCAN_SLOWNESS=\$(awk -v p="\$probe_ms" -v r=$REFERENCE_PROBE_MS 'BEGIN { s = p / r; if (s < 1) s = 1; printf "%.2f", s }')
export VCAN_SLOWNESS
echo "== vcan: vcan-probe here: \$probe_ms ms (reference $REFERENCE_PROBE_MS ms, host $host_probe_ms ms): slowness factor \$VCAN_SLOWNESS"
echo "\$probe_ms \$VCAN_SLOWNESS" > "$job/slowness"
echo "== vcan tests"
"$test_bin" --test-threads=1 --nocapture ${filter}
rc=\$?
if [ "$bench" = 0 ]; then
  echo "== vcan bench: not run (VCAN_BENCH=0)"
else
  echo "== vcan bench (reports its figures, does not fail the suite)"
  "$bin/vcan-bench" || echo "== vcan bench: could not finish (exit \$?); its figures are incomplete"
fi
exit \$rc
EOF
chmod +x "$job/cmd"

if [ "$hogs" -gt 0 ]; then
  echo "== vcan: slowing the tests down on purpose: $hogs busy loops on the host beside them"
  for _ in $(seq "$hogs"); do
    sh -c 'while :; do :; done' &
    hog_pids="$hog_pids $!"
  done
fi

started=$(date +%s)
rc=0
if [ "$where" = host ]; then
  echo "== vcan: running on the host's vcan0"
  (cd "$job" && sh ./cmd) > "$job/out.log" 2>&1 || rc=$?
  place="the host's vcan0"
else
  echo "== vcan: running inside the VM (qemu TCG, Debian $(ls "$vm/root/lib/modules" | head -1))"
  VM_DIR=$vm VM_SMP=${VM_SMP:-2} VM_TIMEOUT=${VM_TIMEOUT:-2700} VM_KEEP=$keep \
    sh "$here/run-vm.sh" "$job" || rc=$?
  place="vcan0 inside the VM"
  [ -f "$job/boot.log" ] && sed 's/^/   /' "$job/boot.log"
fi
elapsed=$(( $(date +%s) - started ))
stop_hogs
[ -f "$job/out.log" ] && cat "$job/out.log"

# The count of tests that ran, from libtest's summary line.
summary=$(grep -E '^test result: ' "$job/out.log" 2>/dev/null | head -1 || true)
passed=$(echo "$summary" | sed -n 's/.* \([0-9]*\) passed.*/\1/p')
failed=$(echo "$summary" | sed -n 's/.* \([0-9]*\) failed.*/\1/p')
passed=${passed:-0}; failed=${failed:-0}
ran=$(( passed + failed ))
slowness=$(cut -d' ' -f2 "$job/slowness" 2>/dev/null || echo "unknown")
echo "== vcan: $ran tests ran on $place in ${elapsed} s at slowness factor $slowness: $passed passed, $failed failed"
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
