#!/usr/bin/env bash
# Installs the Debian packages baker needs. Idempotent: when every package is present it
# only runs dpkg-query and returns in well under a second.
set -euo pipefail
packages=(
  build-essential cmake pkg-config python3
  libembree-dev libopenmesh-dev libopenimageio-dev openimageio-tools libtinygltf-dev
  libglm-dev libosmesa6-dev libgtest-dev libtbb-dev nlohmann-json3-dev libcli11-dev
  libbenchmark-dev libfmt-dev libstb-dev
)
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "setup: installing ${missing[*]}" >&2
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
