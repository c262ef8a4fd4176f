#!/usr/bin/env bash
# Installs the Debian packages the build and tests need, only those missing.
# Usage: tools/deps.sh PACKAGE...   (uses apt-get; as root, or through sudo when available)
#        tools/deps.sh --check PACKAGE...   (installs nothing: names the missing ones, exit 1)
set -euo pipefail
check=0
if [ "${1:-}" = "--check" ]; then check=1; shift; fi
missing=()
for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if [ $check -eq 1 ]; then
    echo "missing Debian packages: ${missing[*]}; install them with: make deps" >&2
    exit 1
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "deps.sh: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
    SUDO=sudo
fi
echo "deps.sh: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq >/dev/null
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
