#!/usr/bin/env bash
# caisson-gui headless (OSMesa) with grains and a free wall:
#  1. bucket_small (its bed of small_bed.csv) for a few dozen steps: the slice has the grains the plane cuts drawn
#     in the grain colour map (counted on pixels inside the slice image), with their colour bar; the plots of dP,
#     embedment, mean contact force and mean particle speed are drawn; frame time with the grains is printed.
#  2. the same with the grains switched off (--grains none): no pixel in the grain colour map.
#  3. a free wall (tests/gui/free_wall.toml, no grains) steered by `--set wall.force_N=F@K`: the change is in
#     steering.csv at step K; the wall is at rest up to step K and accelerates by F / m from the step after it
#     (the fluid at rest: v = -F / m dt after one step, to 1e-9); the outline drawn in the slice has followed the
#     wall down to where the monitors' velocities put it (1.5 px).
#  4. the free wall on bucket_small's grains (--override wall.mode=free), its force steered: `caisson replay`
#     reproduces the monitors bit for bit.
#   gui_grains.sh CAISSON_GUI_HEADLESS CHECK_FRAME CAISSON SOURCE_DIR
set -eu
headless=$1; check=$2; caisson=$3; src=$4
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
export -n DISPLAY

# 1. grains drawn (each grain covers about 40..250 px at this size; 2500 px is a third of what 80 cut grains give)
"$headless" "$src/data/scenes/bucket_small.toml" --steps 60 --out "$tmp/g" --set output.every_steps=5@0 \
  --min-frames 40 --screenshot "$tmp/g.png" --layout "$tmp/g.json" > "$tmp/g.txt"
"$check" "$tmp/g.png" "$tmp/g.json" --grains-min 2500
grep -q '"grains_total": 3[0-9][0-9],' "$tmp/g.json" || { echo "expected the ~350 grains of small_bed.csv"; exit 1; }
cut=$(sed 's/.*"grains_cut": \([0-9]*\).*/\1/' "$tmp/g.json")
[ "$cut" -ge 40 ] || { echo "only $cut grains cut by the slice plane"; exit 1; }
for p in "dP [Pa]" "embedment [m]" "mean contact force [N]" "mean particle speed [m/s]"; do
  grep -qF "\"$p\"" "$tmp/g.json" || { echo "plot \"$p\" not drawn"; exit 1; }
done
# the monitors behind those plots are numbers in every row (dP, embedment, contact force, particle speed)
awk -F, 'NR > 1 { for (c = 3; c <= 6; ++c) if ($c == "" || $c == "nan") { print "row " NR " column " c ": " $c; bad = 1 } }
         END { exit bad }' "$tmp/g/monitors.csv"
tail -1 "$tmp/g/monitors.csv" | grep -q "^60,"
grep -E "^(frames|frame time|snapshots)" "$tmp/g.txt"  # frame times with the grains drawn

# 2. grains switched off
"$headless" "$src/data/scenes/bucket_small.toml" --steps 20 --out "$tmp/n" --grains none \
  --screenshot "$tmp/n.png" --layout "$tmp/n.json" > /dev/null
"$check" "$tmp/n.png" "$tmp/n.json" --grains-max 0
grep -q '"grains_drawn": 0,' "$tmp/n.json"

# 3. the free wall steered: F = 0.4 N at step 20 on m = 0.02 kg (dt = 1e-4 s)
F=0.4; K=20; m=0.02; dt=1e-4
"$headless" "$src/tests/gui/free_wall.toml" --steps 200 --out "$tmp/w" --set wall.force_N=$F@$K \
  --screenshot "$tmp/w.png" --layout "$tmp/w.json" > /dev/null
grep -q "^$K,wall.force_N,0.4000000000000000[0-9]$" "$tmp/w/steering.csv"
[ "$(wc -l < "$tmp/w/steering.csv")" -eq 2 ]
grep -qF '"wall velocity [m/s]"' "$tmp/w.json"
# monitors.csv: column 15 is wall_velocity_m_s; one row per step (output.every_steps = 1 in the scene)
awk -F, -v K=$K -v F=$F -v m=$m -v dt=$dt 'NR == 1 { if ($15 != "wall_velocity_m_s") { print "column 15 is " $15; exit 1 } next }
  { step = $1; v = $15 + 0 }
  step <= K && v != 0 { print "the wall moved before the change: step " step ", v = " v; bad = 1 }
  step == K + 1 { want = -F / m * dt; if (v - want > 1e-9 * -want || want - v > 1e-9 * -want) {
                    print "step " step ": v = " v ", F / m dt = " want; bad = 1 } }
  step > K + 1 && v >= prev { print "the wall does not accelerate down at step " step; bad = 1 }
  { prev = v }
  END { exit bad }' "$tmp/w/monitors.csv"
# where the wall is at the end: its start (12 mm) plus the velocities times dt (the DEM moves it by v dt a step)
tip=$(awk -F, -v dt=$dt 'NR > 2 { z += $15 * dt } END { printf "%.9g", 0.012 + z }' "$tmp/w/monitors.csv")
echo "free wall: tip at $tip m after 200 steps (from 0.012 m)"
awk -v t=$tip 'BEGIN { exit !(t < 0.012 - 0.002) }' || { echo "the wall moved less than 2 mm"; exit 1; }
"$check" "$tmp/w.png" "$tmp/w.json" --grains-max 0 --no-suction --wall-tip-z-m "$tip" --dx-m 1.5e-3
# 4. the free wall on the grains (bucket_small with --override), its force steered: replay reproduces the run
"$headless" "$src/data/scenes/bucket_small.toml" --override wall.mode=free wall.force_N=0.0 --steps 40 --out "$tmp/r" \
  --set wall.force_N=0.3@10 --set output.every_steps=10@0 > /dev/null
grep -q '^mode = "free"$' "$tmp/r/scene.toml"
grep -q "^10,wall.force_N,0.2999999999999999[0-9]$" "$tmp/r/steering.csv"
"$caisson" replay "$tmp/r" | tee "$tmp/r.txt"
grep -q "^identical" "$tmp/r.txt"
echo "caisson-gui grain and free-wall checks passed"
