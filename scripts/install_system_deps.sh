#!/usr/bin/env bash
# Debian packages the tests use: chromium (headless test of the control page) and OSMesa (MuJoCo
# offscreen rendering without a GPU). Installs only what is missing; needs root or passwordless sudo.
set -euo pipefail
missing=()
[ -x /usr/bin/chromium ] || missing+=(chromium)
ldconfig -p 2>/dev/null | grep -q libOSMesa || missing+=(libosmesa6)
[ ${#missing[@]} -eq 0 ] && exit 0
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo -n"
echo "installing: ${missing[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
