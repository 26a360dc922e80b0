#!/usr/bin/env bash
# Headless MuJoCo rendering needs EGL + Mesa. Install them when we can (root + apt), otherwise say how.
set -euo pipefail
missing=()
for lib in libEGL.so.1 libGL.so.1; do
  ldconfig -p 2>/dev/null | grep -q "$lib" || missing+=("$lib")
done
[ -e /usr/lib/x86_64-linux-gnu/dri/swrast_dri.so ] || [ -d /usr/lib/x86_64-linux-gnu/dri ] || missing+=(mesa-dri)
[ ${#missing[@]} -eq 0 ] && exit 0
pkgs="libegl1 libegl-mesa0 libgl1-mesa-dri"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "installing EGL/Mesa for headless rendering: $pkgs"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $pkgs
else
  echo "error: headless rendering needs EGL/Mesa (missing: ${missing[*]}). Run: sudo apt-get install -y $pkgs" >&2
  exit 1
fi
