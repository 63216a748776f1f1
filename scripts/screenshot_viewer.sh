#!/usr/bin/env bash
# Record a simulated run and take a screenshot of the rerun viewer showing it, without a screen.
#
# Needs Debian's xvfb, xauth and mesa-vulkan-drivers (the viewer renders with Vulkan; mesa's
# software rasteriser is enough):  apt-get install xvfb xauth mesa-vulkan-drivers
#
# usage: scripts/screenshot_viewer.sh [OUT.png] [SECONDS]
#   OUT.png   default docs/images/viewer.png
#   SECONDS   simulated run length, default 180
# env: PYTHON (default python3), RERUN (default: rerun on PATH, else "$PYTHON -m rerun")
set -euo pipefail

cd "$(dirname "$0")/.."
out="${1:-docs/images/viewer.png}"
seconds="${2:-180}"
python="${PYTHON:-python3}"
if [[ -n "${RERUN:-}" ]]; then
    read -r -a rerun <<<"$RERUN"
elif command -v rerun >/dev/null; then
    rerun=(rerun)
elif [[ -x "$(dirname "$(command -v "$python")")/rerun" ]]; then
    rerun=("$(dirname "$(command -v "$python")")/rerun")
else
    rerun=("$python" -m rerun)
fi
command -v xvfb-run >/dev/null || { echo "xvfb-run missing: apt-get install xvfb xauth mesa-vulkan-drivers" >&2; exit 2; }

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$python" -m robot_runtime run --duration "$seconds" --seed 3 --record "$work/run.rrd" --robot-name explorer
mkdir -p "$(dirname "$out")"
# The viewer loads the file, draws it with the recording's default layout, saves and quits.
# RUST_LOG=error keeps its start-up warnings (software renderer, container) out of the picture;
# the screen is larger than the window so the pointer (at the screen centre) hovers nothing.
RUST_LOG="${RUST_LOG:-error}" xvfb-run -a -s "-screen 0 4400x2800x24" "${rerun[@]}" "$work/run.rrd" --window-size 1024x640 \
    --screenshot-to "$out"
echo "screenshot: $out"
