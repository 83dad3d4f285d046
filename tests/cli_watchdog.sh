#!/usr/bin/env bash
# The instability watchdog: a known-unstable setting (tau close to 0.5, a flow driven well past Mach 0.1 in a
# periodic box) stops with exit 3 and one line naming the step and the cell; the outputs so far and a diagnostic
# slice are kept. A stable scene with the watchdog on runs to the end. The same for the grains: springs too soft
# pushed hard (overlap above watchdog.max_overlap_fraction) stop the small bucket with the step and the grain.
set -u
caisson=$1; src=$2
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cat > "$tmp/unstable.toml" <<'TOML'
[scene]
name = "unstable"
[domain]
size_m = [0.016, 0.016, 0.002]
periodic = [true, true, true]
[resolution]
dx_m = 1.0e-3
tau = 0.5003
[fluid]
density_kg_m3 = 1000.0
kinematic_viscosity_m2_s = 1.0e-6
body_acceleration_m_s2 = [20.0, 0.0, 0.0]   # lattice force 2e-4: Mach 0.1 after ~300 steps
[watchdog]
every_steps = 10
[run]
steps = 2000
[output]
every_steps = 50
TOML
out=$("$caisson" run "$tmp/unstable.toml" --out "$tmp/run" 2>&1); rc=$?
echo "$out" | tail -3
[ "$rc" = 3 ] || { echo "FAIL: expected exit 3, got $rc"; exit 1; }
grep -qE "numerical instability: step [0-9]+: cell \([0-9]+, [0-9]+, [0-9]+\) at .* m: (Mach|density)" <<<"$out" ||
  { echo "FAIL: the message does not name step, cell and value"; exit 1; }
step=$(grep -oE "instability: step [0-9]+" <<<"$out" | grep -oE "[0-9]+$")
[ "$step" -gt 0 ] && [ "$step" -lt 2000 ] || { echo "FAIL: step $step"; exit 1; }
test -s "$tmp/run/monitors.csv" || { echo "FAIL: monitors.csv lost"; exit 1; }
test -s "$tmp/run/diagnosis_step${step}.csv" || { echo "FAIL: no diagnosis slice"; exit 1; }
rows=$(($(wc -l < "$tmp/run/monitors.csv") - 1))
[ "$rows" -ge 2 ] || { echo "FAIL: monitors up to the failure were not kept ($rows rows)"; exit 1; }
# a stable scene (the Poiseuille channel) with the watchdog checking every 10 steps runs to the end
"$caisson" run "$src/data/scenes/poiseuille.toml" --set watchdog.every_steps=10 --steps 1000 --out "$tmp/stable" \
  > /dev/null 2>&1 || { echo "FAIL: the stable run did not finish"; exit 1; }
# a bad watchdog range is bad input (exit 2), not an instability
"$caisson" info "$tmp/unstable.toml" --set watchdog.density_min=1.2 > /dev/null 2>&1; rc=$?
[ "$rc" = 2 ] || { echo "FAIL: bad watchdog range gave $rc"; exit 1; }
# Grains: springs too soft (T_C = 5 ms instead of 0.88 ms) pushed hard (the bed under 50 g) let the grains overlap
# by more than watchdog.max_overlap_fraction (0.1) of the smaller diameter: exit 3, one line with step, grain, overlap.
small="$src/data/scenes/bucket_small.toml"
out=$("$caisson" run "$small" --set dem.collision_time_s=0.005 --set "dem.gravity_m_s2=[0, 0, -500]" \
  --set watchdog.every_steps=10 --steps 600 --out "$tmp/soft" 2>&1); rc=$?
echo "$out" | grep instability
[ "$rc" = 3 ] || { echo "$out" | tail -3; echo "FAIL: soft springs: expected exit 3, got $rc"; exit 1; }
grep -qE "numerical instability: step [0-9]+: grain [0-9]+ at \([-0-9.e]+, [-0-9.e]+, [-0-9.e]+\) m: overlap [0-9.e-]+ of the smaller diameter with (grain [0-9]+|the wall|the domain face [xyz][-+]), above 0.1 " <<<"$out" ||
  { echo "FAIL: the grain alarm does not name step, grain, partner and overlap"; exit 1; }
gstep=$(grep -oE "instability: step [0-9]+" <<<"$out" | grep -oE "[0-9]+$")
[ "$gstep" -gt 0 ] && [ "$gstep" -lt 600 ] && [ $((gstep % 10)) = 0 ] || { echo "FAIL: grain alarm at step $gstep"; exit 1; }
test -s "$tmp/soft/particles.csv" || { echo "FAIL: no particles.csv for diagnosis"; exit 1; }
test -s "$tmp/soft/diagnosis_step${gstep}.csv" || { echo "FAIL: no diagnosis slice"; exit 1; }
# the small bucket as it is, with the watchdog every 10 steps, runs to the end
"$caisson" run "$small" --set watchdog.every_steps=10 --steps 300 --out "$tmp/small" > /dev/null 2>&1 ||
  { echo "FAIL: the small bucket did not finish"; exit 1; }
# a bad overlap fraction is bad input (exit 2)
"$caisson" info "$small" --set watchdog.max_overlap_fraction=0 > /dev/null 2>&1; rc=$?
[ "$rc" = 2 ] || { echo "FAIL: bad max_overlap_fraction gave $rc"; exit 1; }
echo "watchdog checks passed (fluid: fired at step $step; grains: at step $gstep)"
