#!/usr/bin/env bash
# Build the wheel (`pip wheel .`), install it with the pinned dependencies into a clean venv
# outside the checkout and run `exo demo` there: the shipped data (DDS profiles, configs,
# actuators.yaml, the demo bag, the .msg files) must come from the installed package.
# Usage: scripts/wheel_check.sh   (uses .venv's Python 3.12; make venv first)
# Environment: VENV=<dir> the project venv (default <repo>/.venv); KEEP=1 keeps the temp dir.
TAG=wheel_check
# shellcheck source=scripts/common.sh
source "$(dirname "${BASH_SOURCE[0]}")/common.sh"

PY="$VENV/bin/python"

[ -x "$PY" ] || die "no $PY: run 'make venv' first"
TMP="$(mktemp -d /tmp/exo-wheel-check.XXXXXX)"
if [ -z "${KEEP:-}" ]; then trap 'rm -rf "$TMP"' EXIT; fi
export PIP_NO_INPUT=1 PIP_DISABLE_PIP_VERSION_CHECK=1
start=$(date +%s)

log "building the wheel"
# A copy of the tracked files, so that no stale build/ of the checkout ends up in the wheel.
mkdir -p "$TMP/src"
git -C "$ROOT" ls-files -z | (cd "$ROOT" && xargs -0 cp --parents -t "$TMP/src")
"$PY" -m pip wheel -q --no-deps -w "$TMP/dist" "$TMP/src" || die "pip wheel failed"
WHEEL="$(ls "$TMP"/dist/exo-*.whl)"
log "$(basename "$WHEEL"): $(du -k "$WHEEL" | cut -f1) KiB"

log "installing it with the pinned dependencies into a clean venv"
"$PY" -m venv "$TMP/venv"
"$TMP/venv/bin/python" -m pip install -q -c "$ROOT/scripts/constraints.txt" "$WHEEL" \
    || die "pip install of the wheel failed"
rm -rf "$TMP/src"  # nothing of the checkout left to fall back on

cd "$TMP"
env -u PYTHONPATH "$TMP/venv/bin/python" - "$TMP/venv" <<'PYEOF' || die "resources not installed"
import sys
from pathlib import Path

from exo_core import resources
from exo_msgs_py import dds

venv = Path(sys.argv[1]).resolve()
for path in (resources.data_root(), resources.demo_bag(), resources.msg_dir(),
             resources.config_file("actuators.yaml"), dds.loopback_profile_path()):
    assert path.resolve().is_relative_to(venv) and path.exists(), path
print(f"[wheel_check] package data in {resources.data_root()}", file=sys.stderr)
PYEOF
t0=$EPOCHREALTIME
env -u PYTHONPATH "$TMP/venv/bin/exo" demo --quiet --out "$TMP/demo_out" >"$TMP/demo.log" 2>&1 \
    || { cat "$TMP/demo.log" >&2; die "exo demo failed"; }
grep -q "torque RMSE against the bag's ground truth" "$TMP/demo.log" \
    || { cat "$TMP/demo.log" >&2; die "exo demo printed no RMSE against the truth"; }
t1=$EPOCHREALTIME
[ -d "$TMP/demo_out" ] || die "exo demo wrote no output bag"
env -u PYTHONPATH "$TMP/venv/bin/exo" --help >/dev/null || die "exo --help failed"
log "exo demo from the wheel: $("$PY" -c "print(f'{$t1 - $t0:.1f}')") s; check done in $(( $(date +%s) - start )) s"
