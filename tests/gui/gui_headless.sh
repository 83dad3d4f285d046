#!/usr/bin/env bash
# caisson-gui end to end, headless (OSMesa): a scripted, steered run of the demo writes the run directory of
# `caisson run` (+ run_info.toml); its frame has the panels where they belong (check_frame, on pixels); the
# interface's own steering requests are applied and timed; frame time with the solver running is printed;
# `caisson replay` reproduces the monitors bit for bit and finds a tampered monitors.csv. The probe holds the run
# short of its end until its requests are applied (however loaded the machine), and the run still ends at step 240.
#   gui_headless.sh CAISSON_GUI CAISSON_GUI_HEADLESS CAISSON CHECK_FRAME SOURCE_DIR
set -eu
gui=$1; headless=$2; caisson=$3; check=$4; src=$5
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
# `caisson-gui --headless` hands over to caisson-gui-headless (no GLX in this process, no display needed).
env -u DISPLAY "$gui" --headless "$src/data/scenes/bucket_fluid.toml" --steps 240 --out "$tmp/run" \
  --set suction.velocity_m_s=0.00842@80 --set output.every_steps=20@100 --probe-latency 6 \
  --screenshot "$tmp/frame.png" --layout "$tmp/layout.json" | tee "$tmp/log.txt"
for f in scene.toml monitors.csv steering.csv run_info.toml; do test -s "$tmp/run/$f"; done
grep -q "^80,suction.velocity_m_s,0.0084200000000000004$" "$tmp/run/steering.csv"
grep -q "^100,output.every_steps,20$" "$tmp/run/steering.csv"
n=$(grep -c ",output.every_steps," "$tmp/run/steering.csv")
[ "$n" -eq 7 ] || { echo "expected 6 interface requests + 1 scripted cadence change in steering.csv, got $n"; exit 1; }
grep -q "^frames: .*frame time with the solver running" "$tmp/log.txt"
grep -q "^steering latency (6 requests)" "$tmp/log.txt"
tail -1 "$tmp/run/monitors.csv" | grep -q "^240,"
"$check" "$tmp/frame.png" "$tmp/layout.json" --grains-max 0  # (a scene without grains: none drawn)
# replay: identical, then a tampered row is found (exit 1, with the step)
"$caisson" replay "$tmp/run" | tee "$tmp/replay.txt"
grep -q "^identical" "$tmp/replay.txt"
awk -F, 'BEGIN{OFS=","} NR==3{ $11 = $11 * 1.000001 } {print}' "$tmp/run/monitors.csv" > "$tmp/m.csv"
mv "$tmp/m.csv" "$tmp/run/monitors.csv"
step=$(sed -n 3p "$tmp/run/monitors.csv" | cut -d, -f1)
set +e
"$caisson" replay "$tmp/run" > "$tmp/replay2.txt"; rc=$?
set -e
cat "$tmp/replay2.txt"
[ "$rc" -eq 1 ] || { echo "replay of a tampered run: exit $rc, expected 1"; exit 1; }
grep -q "DIFFERENT from step $step on" "$tmp/replay2.txt"
grep -q "step $step, kinetic_energy_J" "$tmp/replay2.txt"
# a steering key the scene cannot take: exit 2, the error named (and no crash on a 1 x 16 x 1 channel)
set +e
"$headless" "$src/data/scenes/poiseuille.toml" --steps 30 --out "$tmp/bad" --set suction.velocity_m_s=0.01@10 2> "$tmp/bad.txt"; rc=$?
set -e
[ "$rc" -eq 2 ] || { echo "a bad steering key: exit $rc, expected 2"; exit 1; }
grep -q "suction.velocity_m_s: the scene has no \[suction\] section" "$tmp/bad.txt"
echo "caisson-gui headless checks passed"
