#!/bin/sh
# build-initramfs.sh ROOT OUT: ROOT is where the debs were dpkg -x'ed
set -eu
ROOT=$(realpath $1); OUT=$(realpath -m $2)
KVER=$(ls $ROOT/lib/modules | head -1)
K=$ROOT/lib/modules/$KVER/kernel
S=$(mktemp -d)
mkdir -p $S/bin $S/lib/modules $S/proc $S/sys $S/dev $S/host $S/job
cp $ROOT/bin/busybox $S/bin/busybox
for f in drivers/virtio/virtio_ring drivers/virtio/virtio drivers/virtio/virtio_pci_modern_dev \
         drivers/virtio/virtio_pci_legacy_dev drivers/virtio/virtio_pci fs/netfs/netfs \
         fs/fscache/fscache net/9p/9pnet net/9p/9pnet_virtio fs/9p/9p net/can/can \
         net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan; do
  if [ -f $K/$f.ko ]; then cp $K/$f.ko $S/lib/modules/
  elif [ -f $K/$f.ko.xz ]; then $ROOT/bin/busybox xz -dc $K/$f.ko.xz > $S/lib/modules/$(basename $f).ko
  elif [ -f $K/$f.ko.zst ]; then zstd -qdc $K/$f.ko.zst > $S/lib/modules/$(basename $f).ko
  else echo "missing module $f" >&2; exit 1; fi
done
cp "$(dirname "$0")/init" $S/init; chmod +x $S/init
(cd $S && find . | $ROOT/bin/busybox cpio -o -H newc 2>/dev/null | gzip -1) > $OUT
rm -rf $S
