#!/usr/bin/env bash
# Build the exo_msgs rosidl package from exo_msgs_py/msg/*.msg (and tf2_msgs from
# exo_msgs_py/tf2_msgs when the venv lacks it) and install them into a venv.
# Usage: scripts/build_msgs.sh [VENV]   (default: <repo>/.venv)
# Build dir: $VENV/build/exo_msgs (outside the source tree). Full log: $VENV/build/exo_msgs.log
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$(cd "${1:-$ROOT/.venv}" && pwd)"
SRC="$ROOT/exo_msgs_py"
BUILD="$VENV/build/exo_msgs"
LOG="$VENV/build/exo_msgs.log"
PY="$VENV/bin/python3"

die() {
    printf '[build_msgs] ERROR: %s\n' "$*" >&2
    if [ -f "$LOG" ]; then
        printf '[build_msgs] last lines of %s:\n' "$LOG" >&2
        tail -n 40 "$LOG" >&2
    fi
    exit 1
}

[ -x "$PY" ] || die "no python in $VENV (run scripts/bootstrap.sh first)"
command -v cmake >/dev/null || die "cmake not found: install cmake (>= 3.22) and a C/C++ compiler"
command -v c++ >/dev/null || command -v g++ >/dev/null || die "no C++ compiler found: install g++"
"$PY" -c 'import rosidl_adapter, catkin_pkg, ament_package' 2>/dev/null \
    || die "rosidl build tools missing in $VENV: pip install -e '.[msgbuild]'"

mkdir -p "$VENV/build"
: > "$LOG"
export AMENT_PREFIX_PATH="$VENV"
export CMAKE_PREFIX_PATH="$VENV"
export PATH="$VENV/bin:$PATH"
jobs="$(nproc 2>/dev/null || echo 2)"

# build_package NAME SOURCE_DIR BUILD_DIR
build_package() {
    local name="$1" src="$2" build="$3"
    mkdir -p "$build"
    printf '[build_msgs] configuring %s (log: %s)\n' "$name" "$LOG" >&2
    cmake -S "$src" -B "$build" \
        -DCMAKE_BUILD_TYPE=Release \
        -DCMAKE_PREFIX_PATH="$VENV" \
        -DCMAKE_INSTALL_PREFIX="$VENV" \
        -DPython3_EXECUTABLE="$PY" \
        -DPython3_FIND_VIRTUALENV=ONLY \
        -DBUILD_TESTING=OFF >>"$LOG" 2>&1 || die "cmake configure of $name failed"
    printf '[build_msgs] building %s with %s jobs\n' "$name" "$jobs" >&2
    cmake --build "$build" -j "$jobs" >>"$LOG" 2>&1 || die "build of $name failed"
    # Remove what a previous build installed (e.g. a message that has since been deleted).
    if [ -f "$build/install_manifest.txt" ]; then
        xargs -d '\n' rm -f < "$build/install_manifest.txt"
    fi
    cmake --install "$build" >>"$LOG" 2>&1 || die "install of $name into $VENV failed"
}

build_package exo_msgs "$SRC" "$BUILD"
"$PY" -c 'from exo_msgs.msg import MarkerSet' >>"$LOG" 2>&1 \
    || die "exo_msgs built but 'from exo_msgs.msg import MarkerSet' fails in $VENV"
# tf2_msgs (for /tf from the live nodes): the ROS wheels on PyPI do not carry it. Built only
# when missing or when this build installed it before (a real ROS install's is kept).
if [ -f "$VENV/build/tf2_msgs/install_manifest.txt" ] \
    || ! "$PY" -c 'from tf2_msgs.msg import TFMessage' >/dev/null 2>&1; then
    build_package tf2_msgs "$SRC/tf2_msgs" "$VENV/build/tf2_msgs"
    "$PY" -c 'from tf2_msgs.msg import TFMessage' >>"$LOG" 2>&1 \
        || die "tf2_msgs built but 'from tf2_msgs.msg import TFMessage' fails in $VENV"
fi
printf '[build_msgs] exo_msgs and tf2_msgs installed into %s\n' "$VENV" >&2
