#!/bin/sh
# setup.sh DIR : fetches the Debian pieces (no system-wide install) and builds DIR/root + DIR/initramfs.gz;
# can-utils comes along for the tests (canplayer plays synth's candump logs)
set -eu
P=$(cd "$(dirname "$0")" && pwd)
D=$(realpath -m "$1"); mkdir -p "$D/debs"; cd "$D/debs"
apt-get update -qq
KPKG=$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
QPKGS=$(apt-get install -s --no-install-recommends qemu-system-x86 2>/dev/null | awk '/^Inst/{print $2}')
# the simulate above lists only what is not installed yet; qemu-system-x86 itself is always there
apt-get -o APT::Sandbox::User=root download -q $KPKG busybox-static qemu-system-x86 $QPKGS can-utils
mkdir -p "$D/root"
for f in ./*.deb; do dpkg -x "$f" "$D/root"; done
cp "$P/init" "$P/build-initramfs.sh" "$P/run-vm.sh" "$D/"
sh "$D/build-initramfs.sh" "$D/root" "$D/initramfs.gz"
# uncompressed ELF vmlinux: qemu boots it via PVH, skipping SeaBIOS real-mode boot and the xz
# decompression under TCG (~3 s saved per boot)
KVER=$(ls "$D/root/lib/modules" | head -1)
/usr/bin/python3 - "$D/root/boot/vmlinuz-$KVER" "$D/vmlinux" <<'PY'
import lzma, sys
d = open(sys.argv[1], 'rb').read(); i = d.find(b'\xfd7zXZ\x00')
open(sys.argv[2], 'wb').write(lzma.LZMADecompressor(format=lzma.FORMAT_XZ).decompress(d[i:]))
PY
