#!/usr/bin/env bash
# Set up rig_sim from nothing, or do nothing when already set up:
#   1. .venv/ with every pinned dependency of requirements.txt (ROS 2 Jazzy from PyPI wheels),
#   2. the ROS_ENV.md pitfalls fixed in the venv (CMake export paths),
#   3. colcon build of rig_interfaces (C and Python type supports only: what rclpy needs) and rig_sim into install/,
#   4. the numba kernels compiled into their cache.
# Each step runs only when its inputs changed (stamps in .venv/ and install/).
set -euo pipefail
unset PYTHONDONTWRITEBYTECODE  # keep compiled bytecode: see tools/env.sh
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
VENV="$ROOT/.venv"
PY="${PYTHON:-python3}"
t0=$(date +%s%N)
say() { echo "[setup] $*"; }
hash_of() { cat "$@" 2>/dev/null | sha256sum | cut -c1-16; }

# Progress: every running step is a file in $STATE (start time, label); a ticker prints each one every 10 s with
# its elapsed time and its share (pip: packages collected / being installed; colcon: make's percentage), so a
# first set-up is never silent for long, on a terminal or in a CI log (plain lines, no carriage returns).
STATE="$ROOT/build/.setup-steps"
mkdir -p "$STATE" "$ROOT/log"
rm -f "$STATE"/*
step_begin() {  # $1 key, $2 label
  echo "$(date +%s) $2" > "$STATE/$1"
  say "$2 ..."
}
step_end() {  # $1 key
  local t label
  read -r t label < "$STATE/$1" || return 0
  rm -f "$STATE/$1"
  say "$label: done in $(( $(date +%s) - t )) s"
}
share_of() {  # $1 key: the step's progress in words
  case "$1" in
    pip*) local f="$ROOT/log/setup-$1.txt" n
          n=$(grep -c '^Collecting ' "$f" 2>/dev/null || true)
          if grep -q '^Installing collected packages' "$f" 2>/dev/null; then echo "${n:-0} packages downloaded, installing"
          else echo "${n:-0} packages collected"; fi ;;
    colcon) local pct
            pct=$(grep -ho '^\[ *[0-9]*%\]' "$ROOT"/log/latest_build/rig_interfaces/stdout.log 2>/dev/null | tail -1 \
                  | tr -dc '0-9')
            if [ -n "$pct" ]; then echo "rig_interfaces $pct % built"; else echo "rig_interfaces: cmake + rosidl generation"; fi ;;
    kernels) echo "compiling (a cold compile is ~15 s of CPU)" ;;
    venv) echo "python -m venv with its pip" ;;
  esac
}
ticker() {
  while sleep 10 </dev/null >/dev/null 2>&1; do
    for f in "$STATE"/*; do
      [ -e "$f" ] || continue
      local t label
      read -r t label < "$f" || continue
      say "  ... $label: $(( $(date +%s) - t )) s, $(share_of "$(basename "$f")")"
    done
  done
}
ticker &
TICKER=$!
trap 'kill "$TICKER" 2>/dev/null || true' EXIT

# 1. virtual environment + pinned requirements, 2. CMake path fix, 3. colcon build.
# On a fresh install the part of requirements.txt after "# @phase2" installs while colcon builds.
pip_install() {  # $1: key (pip1, pip2), $2: requirements text; pip's lines go to log/setup-<key>.txt
  local rc=0
  "$VENV/bin/python" -m pip install --disable-pip-version-check --progress-bar off --no-compile -r /dev/stdin <<<"$2" \
    > "$ROOT/log/setup-$1.txt" 2>&1 || rc=$?
  grep -E "^(ERROR|WARNING)" "$ROOT/log/setup-$1.txt" | grep -v "^WARNING: Location 'file://" || true
  return $rc
}

fix_cmake_paths() {  # pitfall 1: the wheels' CMake exports point at the wheel build machine's Python
  [ -f "$VENV/.stamp-cmake" ] && return 0
  local inc pure
  inc=$("$VENV/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['include'])")
  pure=$("$VENV/bin/python" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
  say "fixing CMake export paths -> $inc, $pure"
  { grep -rlZ --include='*.cmake' -e '/opt/python/cp311-cp311' "$VENV/share" 2>/dev/null || true; } \
    | xargs -0 -r sed -i \
      -e "s#/opt/python/cp311-cp311/include/python3.11#${inc}#g" \
      -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages#${pure}#g"
  touch "$VENV/.stamp-cmake"
}

build_hash() {
  { cat package.xml setup.py setup.cfg colcon.defaults requirements.txt;
    find rig_interfaces config resource launch -type f | sort | xargs cat;
    find rig_sim analysis -name __init__.py | sort; } | sha256sum | cut -c1-16
}

colcon_build() {  # symlink install: editing Python sources needs no rebuild
  step_begin colcon "colcon build (rig_interfaces: C + Python type supports, rig_sim)"
  mkdir -p build/.colcon log
  (
    export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH"
    export COLCON_DEFAULTS_FILE="$ROOT/colcon.defaults" COLCON_HOME="$ROOT/build/.colcon"
    # colcon passes "-j<cores> -l<cores>" to make; the load limit serialises the build on a busy machine
    export MAKEFLAGS="${MAKEFLAGS:--j$(nproc)}"
    "$VENV/bin/colcon" --log-base log build --symlink-install --event-handlers console_cohesion- summary+ \
      --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF -DRIG_INTERFACES_CPP=OFF \
      > log/colcon-build.txt 2>&1
  ) || { cat log/colcon-build.txt; echo "[setup] ERROR: colcon build failed"; return 1; }
  build_hash > install/.stamp-build
  step_end colcon
}

build_needed() { [ "$(cat install/.stamp-build 2>/dev/null)" != "$(build_hash)" ]; }

if [ ! -x "$VENV/bin/python" ]; then
  step_begin venv "creating $VENV"
  "$PY" -m venv "$VENV"
  step_end venv
fi
req_hash=$(hash_of requirements.txt)
if [ "$(cat "$VENV/.stamp-req" 2>/dev/null)" != "$req_hash" ]; then
  rm -f "$VENV/.stamp-cmake"
  step_begin pip1 "pip: ROS 2 Jazzy wheels and the build tools (first half of requirements.txt)"
  pip_install pip1 "$(sed '/^# @phase2/,$d' requirements.txt)" || { tail -20 log/setup-pip1.txt; exit 1; }
  step_end pip1
  fix_cmake_paths
  build_pid=""
  if build_needed; then colcon_build & build_pid=$!; fi
  step_begin pip2 "pip: numpy, scipy, numba, matplotlib, ... (second half, beside colcon)"
  pip_install pip2 "$(sed -n '/^# @phase2/,$p' requirements.txt)" || { tail -20 log/setup-pip2.txt; exit 1; }
  step_end pip2
  if [ -n "$build_pid" ]; then wait "$build_pid" || exit 1; fi
  "$VENV/bin/python" -c "import rclpy, rosbags, mcap, SALib, scipy, matplotlib" \
    || { echo "[setup] ERROR: requirements did not install (see above)"; exit 1; }
  echo "$req_hash" > "$VENV/.stamp-req"
fi
fix_cmake_paths
if build_needed; then colcon_build || exit 1; fi
# 4. the numba kernels compiled into their on-disk cache (rig_sim/engine/warm.py), so that nodes, tests and
#    `make run` start warm; again only when a kernel source or the numba pin changed (stamp beside the cache)
jit_hash() { cat requirements.txt rig_sim/model/*_eqs.py rig_sim/model/jitcache.py rig_sim/engine/kernel.py \
  rig_sim/engine/warm.py | sha256sum | cut -c1-16; }
if [ "$(cat rig_sim/engine/__pycache__/jit.stamp 2>/dev/null)" != "$(jit_hash)" ]; then
  step_begin kernels "numba kernels into their on-disk cache"
  "$VENV/bin/python" -m rig_sim.engine.warm > log/setup-kernels.txt 2>&1 \
    || { cat log/setup-kernels.txt; echo "[setup] ERROR: kernel compilation failed"; exit 1; }
  step_end kernels
  mkdir -p rig_sim/engine/__pycache__ && jit_hash > rig_sim/engine/__pycache__/jit.stamp
fi
ms=$(( ($(date +%s%N) - t0) / 1000000 ))
say "ready in $((ms / 1000)).$(printf '%03d' $((ms % 1000))) s"
echo "$((ms / 1000))" > build/.setup-seconds
