#!/usr/bin/env bash
# Installs what remarl's build, tests, examples and plots need from Debian 12's packages (clang-16 and
# libfuzzer-16-dev build the fuzz targets of tests/fuzz, scripts/test.sh's fourth stage).
# As root it runs apt-get; otherwise it prints the exact command to run and fails.
set -euo pipefail
packages=(cmake g++ make libeigen3-dev catch2 libbenchmark-dev libmujoco-dev libcli11-dev
          nlohmann-json3-dev python3-matplotlib python3-numpy python3-pil libopenmpi-dev openmpi-bin
          pybind11-dev python3-pybind11 python3-dev python3-pytest clang-16 libfuzzer-16-dev)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "remarl: missing Debian packages. Run as root:" >&2
  echo "  apt-get update && apt-get install -y ${missing[*]}" >&2
  exit 1
fi
echo "remarl: installing ${missing[*]}" >&2
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
