#!/usr/bin/env bash
# Create .venv with Python 3.12, install the pinned dependencies and the project (editable),
# build the exo_msgs rosidl messages into the venv and write the stamp file.
# Non-interactive; safe to re-run (the venv is reused when it has Python 3.12).
#
# Environment: EXO_PYTHON=/path/to/python3.12 overrides the interpreter search;
#              VENV=<dir> overrides the venv location (default: <repo>/.venv).
TAG=bootstrap
# shellcheck source=scripts/common.sh
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

STAMP="$VENV/.exo-stamp"


is_py312() {
    # True if "$1" runs and is CPython 3.12.
    [ -n "$1" ] && "$1" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 12) else 1)' \
        >/dev/null 2>&1
}

find_python() {
    local cand
    if [ -n "${EXO_PYTHON:-}" ]; then
        is_py312 "$EXO_PYTHON" || die "EXO_PYTHON=$EXO_PYTHON is not a working Python 3.12"
        echo "$EXO_PYTHON"; return
    fi
    cand="$(command -v python3.12 || true)"
    if is_py312 "$cand"; then echo "$cand"; return; fi
    local roots=()
    if command -v pyenv >/dev/null 2>&1; then roots+=("$(pyenv root 2>/dev/null || true)"); fi
    roots+=("${PYENV_ROOT:-$HOME/.pyenv}")
    local r
    for r in "${roots[@]}"; do
        [ -n "$r" ] || continue
        for cand in $(ls -d "$r"/versions/3.12.*/bin/python3 2>/dev/null | sort -V -r); do
            if is_py312 "$cand"; then echo "$cand"; return; fi
        done
    done
    cand="$(command -v python3 || true)"
    if is_py312 "$cand"; then echo "$cand"; return; fi
    die "Python 3.12 not found (ROS 2 Jazzy wheels are cp312 only). Install Python 3.12
  (e.g. 'pyenv install 3.12' or your distribution's python3.12 with venv support),
  or point EXO_PYTHON at a python3.12 binary, then re-run 'make venv'."
}

start=$(date +%s)
if [ -x "$VENV/bin/python" ] && is_py312 "$VENV/bin/python"; then
    log "reusing $VENV"
else
    PY="$(find_python)"
    log "creating $VENV with $PY ($("$PY" -V 2>&1))"
    rm -rf "$VENV"
    "$PY" -m venv "$VENV" || die "'$PY -m venv' failed (is the venv module installed?)"
fi
rm -f "$STAMP"

export PIP_NO_INPUT=1 PIP_DISABLE_PIP_VERSION_CHECK=1
log "installing pinned dependencies and the project (editable)"
"$VENV/bin/python" -m pip install -q -c "$ROOT/scripts/constraints.txt" \
    -e "$ROOT[msgbuild,dev]" || die "pip install failed"

log "building exo_msgs"
"$ROOT/scripts/build_msgs.sh" "$VENV"

"$VENV/bin/python" -c 'from exo_msgs.msg import MarkerSet, GaitPhase; import rclpy' \
    || die "exo_msgs or rclpy does not import in $VENV"
date -u +%Y-%m-%dT%H:%M:%SZ > "$STAMP"
log "done in $(( $(date +%s) - start )) s"
