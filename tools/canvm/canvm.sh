#!/usr/bin/env bash
# canvm.sh - run a command where SocketCAN works: on this host if it has vcan0 (or can create it),
# otherwise inside a small QEMU VM whose Debian kernel has CAN, with the host's root filesystem
# mounted read-only over 9p and one host directory mounted writable at the same path.
#
#   tools/canvm/canvm.sh [--vm] [--share DIR] -- COMMAND [ARGS...]
#
# --vm forces the VM; --share DIR (default: the current directory) is the writable directory.
# The command runs as root with vcan0 up, in the current directory; its exit status is returned.
# Needs (installed with apt-get when missing): qemu-system-x86, busybox-static, iproute2.
# Cache: $CANVM_CACHE (default build/canvm): the kernel package and the initramfs.
# What the VM can read: the WHOLE host filesystem, read-only, exported over 9p with
# security_model=none (QEMU serves the files with its own host privileges and the guest's
# root can read everything the user running QEMU can, e.g. /root and /etc/shadow when that is
# root); it can write only the share. The forwarded environment (PATH, HOME, LANG, CI,
# PYTHON*, SINS_*) and the command are quoted (quote.sh) and never executed as shell text.
# Run it only for commands you would run on the host; see tools/canvm/README.md.
# Tuning: CANVM_ACCEL (tcg), CANVM_CPU (max), CANVM_MEM (2048), CANVM_SMP (min(nproc, 2)),
# CANVM_QEMU_EXTRA (more qemu options), CANVM_TIMEOUT (3600 s), CANVM_APPEND (the guest
# kernel's command line; default "clocksource=tsc tsc=reliable": the guest otherwise picks the
# HPET, whose every clock read is an emulated MMIO access under QEMU's global lock, 1.8 us a
# clock_gettime alone and 3.4-5.8 us with the other vCPU reading too, against 0.29-0.38 us).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=tools/canvm/quote.sh
. "$here/quote.sh"
force_vm=0
share=$(pwd)
while [ $# -gt 0 ]; do
    case "$1" in
        --vm) force_vm=1; shift ;;
        --share) share=$(cd "$2" && pwd); shift 2 ;;
        --) shift; break ;;
        *) break ;;
    esac
done
[ $# -gt 0 ] || { echo "usage: $0 [--vm] [--share DIR] -- COMMAND..." >&2; exit 2; }

have_vcan() { ip link show vcan0 >/dev/null 2>&1; }
if [ "$force_vm" = 0 ]; then
    if have_vcan || { ip link add dev vcan0 type vcan 2>/dev/null && ip link set up vcan0; }; then
        ip link set up vcan0 2>/dev/null || true
        exec "$@"
    fi
fi

cache=${CANVM_CACHE:-$share/build/canvm}
mkdir -p "$cache"
"$here/../deps.sh" qemu-system-x86 busybox-static iproute2 cpio
kpkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
[ -n "$kpkg" ] || { apt-get update -qq >/dev/null; kpkg=$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image-[0-9]/ {print $2; exit}'); }
kdir="$cache/$kpkg"
if [ ! -f "$kdir/.ok" ]; then
    rm -rf "$kdir" && mkdir -p "$kdir"
    (cd "$kdir" && apt-get download "$kpkg" >/dev/null 2>&1 && dpkg-deb -x ./*.deb root && rm -f ./*.deb)
    touch "$kdir/.ok"
fi
kver=$(ls "$kdir/root/lib/modules")
initrd="$kdir/initrd.cpio.gz"
if [ ! -f "$initrd" ] || [ "$here/init.sh" -nt "$initrd" ]; then
    ird=$(mktemp -d)
    mkdir -p "$ird"/{bin,proc,sys,dev,mnt,modules}
    cp /bin/busybox "$ird/bin/busybox"
    for a in sh mount umount insmod mkdir cat echo poweroff sleep chroot; do ln -s busybox "$ird/bin/$a"; done
    for m in virtio_ring virtio virtio_pci_legacy_dev virtio_pci_modern_dev virtio_pci netfs fscache \
             9pnet 9pnet_virtio 9p can can-raw can-dev vcan; do
        f=$(find "$kdir/root/lib/modules/$kver" -name "$m.ko" | head -1)
        [ -n "$f" ] || { echo "canvm: module $m not in $kpkg" >&2; exit 1; }
        cp "$f" "$ird/modules/"
    done
    cp "$here/init.sh" "$ird/init" && chmod +x "$ird/init"
    (cd "$ird" && find . | cpio -o -H newc 2>/dev/null | gzip -1 > "$initrd")
    rm -rf "$ird"
fi

# The command, the directory to run it in and the place for its exit status, via the share.
job=$(mktemp -d "$share/.canvm.XXXXXX")
trap 'rm -rf "$job"' EXIT
# Everything is quoted for the VM's /bin/sh (quote.sh): values arrive verbatim, none executed.
canvm_cmd_file "$@" > "$job/cmd"
pwd > "$job/cwd"
echo "$share" > "$job/share"
canvm_env_file > "$job/env"
rel=${job#"$share"/}
cpus=$(nproc); [ "$cpus" -gt 2 ] && cpus=2
timeout "${CANVM_TIMEOUT:-3600}" qemu-system-x86_64 -accel "${CANVM_ACCEL:-tcg}" ${CANVM_QEMU_EXTRA:-} -cpu "${CANVM_CPU:-max}" -m "${CANVM_MEM:-2048}" -smp "${CANVM_SMP:-$cpus}" \
    -nographic -no-reboot -kernel "$kdir/root/boot/vmlinuz-$kver" -initrd "$initrd" \
    -append "console=ttyS0 quiet panic=-1 ${CANVM_APPEND-clocksource=tsc tsc=reliable} canvm_job=$rel" \
    -virtfs local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap \
    -virtfs local,path="$share",mount_tag=share,security_model=none,multidevs=remap \
    </dev/null | grep -v -E '^\s*$|^\[ *[0-9.]+\] ' || true
[ -f "$job/rc" ] || { echo "canvm: the VM ended without an exit status (boot failure?)" >&2; exit 125; }
exit "$(cat "$job/rc")"
