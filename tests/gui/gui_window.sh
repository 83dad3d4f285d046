#!/usr/bin/env bash
# caisson-gui in a GLFW window (GLX on a virtual X server): a scripted run ends by itself once --screenshot is
# given; the frame has the panels where they belong; the run directory is complete.
#   gui_window.sh XVFB_RUN CAISSON_GUI CHECK_FRAME SOURCE_DIR
set -eu
xvfb=$1; gui=$2; check=$3; src=$4
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
. "$src/tests/catalyst/xretry.sh"  # XVFB_SERVER_ARGS: the virtual X server's options (-noreset: see there)
"$xvfb" -a -s "$XVFB_SERVER_ARGS" "$gui" "$src/data/scenes/bucket_fluid.toml" --steps 120 --out "$tmp/run" \
  --set output.every_steps=20@0 --screenshot "$tmp/frame.png" --layout "$tmp/layout.json" | tee "$tmp/log.txt"
for f in scene.toml monitors.csv steering.csv run_info.toml; do test -s "$tmp/run/$f"; done
grep -q "^0,output.every_steps,20$" "$tmp/run/steering.csv"
grep -q "^frames: .*frame time with the solver running" "$tmp/log.txt"
"$check" "$tmp/frame.png" "$tmp/layout.json"
echo "caisson-gui window checks passed"
