#!/usr/bin/env bash
# build_insn_plugin.sh OUT_DIR - builds QEMU's TCG instruction-count plugin (tests/plugin/insn.c)
# against the plugin header of the installed QEMU's own Debian source package (Debian's QEMU
# takes -plugin but ships no plugin binaries). Prints the path of libinsn.so.
set -euo pipefail
out=$(mkdir -p "$1" && cd "$1" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
# build_insn_plugin.sh OUT_DIR profile: the per-PC profile plugin (tools/mcu/insn_profile.c)
if [ "${2:-}" = profile ]; then so="$out/libinsn_profile.so"; else so="$out/libinsn.so"; fi
[ -f "$so" ] && [ "$so" -nt "$here/insn_profile.c" ] && { echo "$so"; exit 0; }
"$here/../deps.sh" libglib2.0-dev pkg-config dpkg-dev xz-utils >&2
ver=$(dpkg-query -W -f='${source:Version}' qemu-system-arm)
src="$out/qemu-src"
if [ ! -f "$src/.ok" ]; then
    rm -rf "$src" && mkdir -p "$src"
    # a private deb-src list for the Debian release this machine runs, used for this download only
    . /etc/os-release
    lists="$src/apt" && mkdir -p "$lists/lists/partial"
    printf 'deb-src http://deb.debian.org/debian %s main\ndeb-src http://deb.debian.org/debian %s-updates main\ndeb-src http://deb.debian.org/debian-security %s-security main\n' \
        "$VERSION_CODENAME" "$VERSION_CODENAME" "$VERSION_CODENAME" > "$lists/sources.list"
    opts=(-o Dir::Etc::SourceList="$lists/sources.list" -o Dir::Etc::SourceParts=/dev/null
          -o Dir::State::Lists="$lists/lists" -o APT::Sandbox::User=root)
    apt-get "${opts[@]}" update -qq >&2
    (cd "$src" && apt-get "${opts[@]}" source --download-only "qemu=$ver" >&2)
    orig=$(ls "$src"/qemu_*.orig.tar.* | head -1)
    tar -xf "$orig" -C "$src" --wildcards '*/include/qemu/qemu-plugin.h' '*/tests/plugin/insn.c'
    touch "$src/.ok"
fi
hdr=$(find "$src" -path '*/include/qemu/qemu-plugin.h' | head -1)
plug=$(find "$src" -path '*/tests/plugin/insn.c' | head -1)
[ "${2:-}" = profile ] && plug="$here/insn_profile.c"
gcc -O2 -shared -fPIC -I"$(dirname "$hdr")" $(pkg-config --cflags glib-2.0) "$plug" \
    $(pkg-config --libs glib-2.0) -o "$so"
echo "$so"
