#!/bin/sh
# init of the canvm initramfs: load virtio/9p/CAN modules, mount the host root read-only and the
# share writable over its own path, bring up vcan0, run the job in a chroot, power off.
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
# Between a frame's send and its delivery to the sockets the kernel queues it per CPU (the
# backlog, 1000 frames by default) and drops it silently when that is full (can_send ignores
# netif_rx's verdict): a stalled vCPU with a node catching up must not lose frames there, where a
# real bus has no such queue. rmem_max lets the node's 4 MiB socket buffer take.
echo 100000 > /proc/sys/net/core/netdev_max_backlog
echo 16777216 > /proc/sys/net/core/rmem_max
for m in virtio_ring virtio virtio_pci_legacy_dev virtio_pci_modern_dev virtio_pci netfs fscache \
         9pnet 9pnet_virtio 9p can can-raw can-dev vcan; do
    insmod /modules/$m.ko || echo "canvm: insmod $m failed"
done
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144 hostroot /mnt || { echo "canvm: no host root"; poweroff -f; }
job=$(sed -n 's/.*canvm_job=\([^ ]*\).*/\1/p' /proc/cmdline)
mkdir -p /share
mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144 share /share
share=$(cat /share/$job/share)
mount -t proc proc /mnt/proc
mount -t sysfs sys /mnt/sys
mount -t devtmpfs dev /mnt/dev
mount -t tmpfs tmp /mnt/tmp
mount -t tmpfs run /mnt/run 2>/dev/null
# the share goes over its own path last: under /tmp or /run it must land on the tmpfs
mkdir -p "/mnt$share" 2>/dev/null
mount --bind /share "/mnt$share" || { echo "canvm: cannot mount the share at $share"; poweroff -f; }
# the job's directory is an argument ($1), never part of the script text; env and cmd hold only
# quoted words (quote.sh), so sourcing and eval run the command and nothing else
chroot /mnt /bin/sh -c '. "$1/env"; export HOME=/tmp; ip link add dev vcan0 type vcan && ip link set up vcan0 && ip link set lo up; cd "$(cat "$1/cwd")" && eval "$(cat "$1/cmd")"; echo $? > "$1/rc"' sh "$share/$job"
sync
umount "/mnt$share" 2>/dev/null
poweroff -f
