#!/bin/sh
# run-vm.sh JOBDIR : boots the vcan VM, runs JOBDIR/cmd (sh script) in a chroot of the host root,
# leaves JOBDIR/out.log, JOBDIR/rc, JOBDIR/boot.log; exits with the command's rc.
# VM_KEEP=A,B: host folders under /tmp or /run that stay visible in the chroot (whose /tmp and
# /run are fresh tmpfs mounts), e.g. a checkout under /tmp.
set -eu
P=${VM_DIR:-$(cd "$(dirname "$0")" && pwd)}
JOB=$(realpath "$1")
rm -f "$JOB/rc" "$JOB/out.log" "$JOB/boot.log"
KVER=$(ls $P/root/lib/modules | head -1)
KERNEL=${VM_KERNEL:-$P/vmlinux}; [ -f "$KERNEL" ] || KERNEL=$P/root/boot/vmlinuz-$KVER
export LD_LIBRARY_PATH=$P/root/usr/lib/x86_64-linux-gnu:$P/root/lib/x86_64-linux-gnu
timeout ${VM_TIMEOUT:-600} $P/root/usr/bin/qemu-system-x86_64 \
  -L $P/root/usr/share/qemu -L $P/root/usr/share/seabios \
  -accel tcg -cpu max -smp ${VM_SMP:-1} -m 1024 -nographic -no-reboot \
  -nodefaults -serial stdio -monitor none \
  -kernel $KERNEL -initrd $P/initramfs.gz \
  -append "console=ttyS0 quiet loglevel=3 panic=-1 jobpath=$JOB keep=${VM_KEEP:-}" \
  -virtfs local,path=/,mount_tag=host,security_model=none,readonly=on,multidevs=remap \
  -virtfs local,path=$JOB,mount_tag=job,security_model=none,multidevs=remap \
  > "$JOB/console.log" 2>&1 || { echo "qemu failed/timeout ($?)" >&2; cat "$JOB/console.log" >&2; exit 99; }
[ -f "$JOB/rc" ] || { echo "no rc from VM" >&2; cat "$JOB/console.log" >&2; exit 98; }
exit $(cat "$JOB/rc")
