#!/usr/bin/env bash
# Installs everything deadend needs on a fresh Debian machine, idempotently:
#   - libtorch 2.13.0 (what tch 0.26 expects), taken from PyPI's torch==2.13.0 wheel,
#     unpacked into a cache outside the clone and linked at .deps/libtorch;
#   - the two CUDA runtime libraries that the wheel's libtorch_cpu.so names as NEEDED
#     (libcudart, libcupti), from their PyPI wheels, so CPU-only machines load it too;
#   - Debian packages the build needs (a C++ compiler for tch's wrapper);
#   - a Python venv with the independent readers the tests use (deploy/python-requirements.txt),
#     in the cache and linked at .deps/python;
#   - the deadend Python package built from this checkout, in a venv of its own linked at
#     .deps/deadend-python (docs/python.md).
# A second run only checks stamps and takes about a second.
#
# Variables (all optional):
#   DEADEND_CACHE   where downloads and the unpacked libtorch live
#                   (default: ${XDG_CACHE_HOME:-$HOME/.cache}/deadend)
#   DEADEND_PYTHON=0      skip the Python package
#   DEADEND_PYTHON_SB3=1  put Stable-Baselines3 and PyTorch in its venv (deploy/test.sh)
#   DEADEND_CUDA=1  also unpack libtorch's CUDA libraries and their PyPI dependencies
#                   (for GPU machines; the CPU build leaves them out so that nothing
#                   links against libraries a CPU machine cannot load)
set -euo pipefail

TORCH_VERSION=2.13.0
CUDART_VERSION="13.0.96.*"
CUPTI_VERSION="13.0.85.*"

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cache=${DEADEND_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/deadend}
flavour=cpu
[ "${DEADEND_CUDA:-0}" = 1 ] && flavour=cuda
dest="$cache/libtorch-$TORCH_VERSION-$flavour"
stamp="$dest/.deadend-complete"

log() { printf 'setup: %s\n' "$*" >&2; }

need_debian() {
  local missing=()
  for pkg in "$@"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed' || missing+=("$pkg")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    log "installing Debian packages: ${missing[*]}"
    local sudo=""
    [ "$(id -u)" -ne 0 ] && sudo=sudo
    $sudo apt-get update -qq
    # No package may start a service here (Debian's prometheus would listen on all
    # addresses): policy-rc.d answering 101 forbids it for the install's duration.
    local guard=""
    if [ ! -e /usr/sbin/policy-rc.d ]; then
      printf '#!/bin/sh\nexit 101\n' | $sudo tee /usr/sbin/policy-rc.d >/dev/null
      $sudo chmod +x /usr/sbin/policy-rc.d
      guard=1
    fi
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
    if [ -n "$guard" ]; then $sudo rm -f /usr/sbin/policy-rc.d; fi
  fi
}

# iproute2: the fleet-across-hosts test builds its hosts as network namespaces;
# prometheus: the metrics test scrapes a running fleet with the real thing;
# openssl: deploy/certs.sh makes the certificates of zenoh's mutual TLS.
need_debian g++ unzip iproute2 prometheus openssl

pick_python() {
  for py in python3 /usr/bin/python3; do
    if command -v "$py" >/dev/null 2>&1 && "$py" -m pip --version >/dev/null 2>&1; then
      echo "$py"; return 0
    fi
  done
  need_debian python3-pip >&2
  echo /usr/bin/python3
}

if [ ! -f "$stamp" ]; then
  py=$(pick_python)
  wheels="$cache/wheels"
  mkdir -p "$wheels"
  log "downloading torch==$TORCH_VERSION and CUDA runtime wheels from PyPI into $wheels"
  "$py" -m pip download -q --no-deps --only-binary=:all: -d "$wheels" \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_25_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 --python-version 3.11 --implementation cp \
    "torch==$TORCH_VERSION"
  "$py" -m pip download -q --no-deps --only-binary=:all: -d "$wheels" \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_25_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 --python-version 3.11 --implementation cp \
    "nvidia-cuda-runtime==$CUDART_VERSION" "nvidia-cuda-cupti==$CUPTI_VERSION"
  tmp="$dest.partial"
  rm -rf "$tmp"
  mkdir -p "$tmp"
  torch_whl=$(ls "$wheels"/torch-"$TORCH_VERSION"-*.whl | head -n 1)
  log "unpacking $(basename "$torch_whl")"
  if [ "$flavour" = cuda ]; then
    unzip -q "$torch_whl" 'torch/lib/*' 'torch/include/*' 'torch/share/*' -d "$tmp/wheel"
  else
    # The CUDA kernels (libtorch_cuda*.so, about 0.5 GB) are left out on CPU machines.
    unzip -q "$torch_whl" 'torch/include/*' 'torch/share/*' \
      'torch/lib/libc10.so' 'torch/lib/libtorch_cpu.so' 'torch/lib/libtorch.so' \
      'torch/lib/libgomp.so.1' 'torch/lib/libshm.so' 'torch/lib/libtorch_global_deps.so' \
      -d "$tmp/wheel"
  fi
  mv "$tmp/wheel/torch/lib" "$tmp/wheel/torch/include" "$tmp/wheel/torch/share" "$tmp/"
  rm -rf "$tmp/wheel"
  for whl in "$wheels"/nvidia_cuda_runtime-*.whl "$wheels"/nvidia_cuda_cupti-*.whl; do
    unzip -q -j -o "$whl" 'nvidia/cu13/lib/libcudart.so.13' 'nvidia/cu13/lib/libcupti.so.13' -d "$tmp/lib" 2>/dev/null || true
  done
  for lib in libcudart.so.13 libcupti.so.13; do
    [ -f "$tmp/lib/$lib" ] || { log "missing $lib after unpacking the CUDA runtime wheels"; exit 1; }
  done
  echo "$TORCH_VERSION" > "$tmp/build-version"
  rm -rf "$dest"
  mv "$tmp" "$dest"
  touch "$stamp"
  log "libtorch $TORCH_VERSION ($flavour) ready in $dest"
fi

mkdir -p "$repo/.deps"
ln -sfn "$dest" "$repo/.deps/libtorch"
log "ok: .deps/libtorch -> $dest"

# The Python readers: one venv per content of the requirements file.
req="$repo/deploy/python-requirements.txt"
req_hash=$(sha256sum "$req" | cut -c1-12)
venv="$cache/python-$req_hash"
if [ ! -f "$venv/.deadend-complete" ]; then
  py=$(pick_python)
  "$py" -c 'import venv' 2>/dev/null || need_debian python3-venv
  log "creating Python venv $venv from $(basename "$req")"
  rm -rf "$venv"
  "$py" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --only-binary=:all: -r "$req"
  touch "$venv/.deadend-complete"
fi
ln -sfn "$venv" "$repo/.deps/python"
log "ok: .deps/python -> $venv"

# The deadend Python package (common/python, docs/python.md): a venv of its own, keyed
# by its requirements (with Stable-Baselines3 and PyTorch when DEADEND_PYTHON_SB3=1, as
# deploy/test.sh asks), into which the wheel maturin builds from this checkout is
# installed again whenever a source it is built from changes (the readers' venv above is
# keyed by its requirements alone and would keep a stale wheel). Its own target folder
# in the cache keeps the dependencies' artefacts between builds. Venvs unused for two
# days go. DEADEND_PYTHON=0 skips all of it.
if [ "${DEADEND_PYTHON:-1}" != 0 ]; then
  export PATH="$HOME/.cargo/bin:$PATH"
  preqs=("$repo/common/python/requirements-test.txt")
  [ "${DEADEND_PYTHON_SB3:-0}" = 1 ] && preqs+=("$repo/common/python/requirements-sb3.txt")
  pvenv="$cache/deadend-python-$(cat "${preqs[@]}" | sha256sum | cut -c1-12)"
  find "$cache" -mindepth 1 -maxdepth 1 -name 'deadend-python-*' -mtime +2 ! -path "$pvenv" -exec rm -rf {} +
  if [ ! -f "$pvenv/.deadend-complete" ]; then
    py=$(pick_python)
    log "creating the deadend package's venv $pvenv"
    rm -rf "$pvenv"
    "$py" -m venv "$pvenv"
    for r in "${preqs[@]}"; do
      "$pvenv/bin/python" -m pip install -q --disable-pip-version-check --only-binary=:all: -r "$r"
    done
    touch "$pvenv/.deadend-complete"
  fi
  touch "$pvenv"
  # The crates the wheel links: common, and (for deadend.benchmark) the evaluator and the
  # planners it builds on.
  src_hash=$(cd "$repo" && find Cargo.toml Cargo.lock common/Cargo.toml common/src common/python \
      actor/eval/Cargo.toml actor/eval/src actor/planners/Cargo.toml actor/planners/src -type f \
      ! -path 'common/python/tests/*' ! -path 'common/python/bench/*' ! -name '*.pyc' -print0 \
    | sort -z | xargs -0 sha256sum | sha256sum | cut -c1-12)
  if [ "$(cat "$pvenv/.deadend-package" 2>/dev/null)" != "$src_hash" ]; then
    log "building the deadend Python package ($src_hash) into $pvenv"
    wheels="$cache/python-wheels"
    rm -rf "$wheels"
    # The `wheel` profile (Cargo.toml): release optimisation without fat LTO, which
    # would re-link the whole tree at every change of the Rust code.
    CARGO_TARGET_DIR="$cache/target-python" "$pvenv/bin/maturin" build --locked --profile wheel \
      -m "$repo/common/python/Cargo.toml" -i "$pvenv/bin/python" --out "$wheels" -q
    "$pvenv/bin/python" -m pip install -q --disable-pip-version-check --no-deps --force-reinstall "$wheels"/deadend-*.whl
    echo "$src_hash" > "$pvenv/.deadend-package"
  fi
  ln -sfn "$pvenv" "$repo/.deps/deadend-python"
  log "ok: .deps/deadend-python -> $pvenv (package $src_hash)"
fi
