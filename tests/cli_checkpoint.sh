#!/usr/bin/env bash
# caisson run --checkpoint-every / --restart: a run stopped at a checkpoint and restarted writes the same
# monitors.csv and steering.csv, byte for byte, as the run that never stopped; only the last two checkpoints are
# kept; a checkpoint of another scene, a truncated one and an end step not after the checkpoint give exit 2 with
# one line naming the file, and leave no run directory behind. The same continuation for the small bucket with its
# grains, the wall fixed and free.
set -u
caisson=$1; src=$2
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
demo="$src/data/scenes/bucket_fluid.toml"; pois="$src/data/scenes/poiseuille.toml"
fail() { echo "FAIL: $*"; exit 1; }
expect_exit() {  # code pattern command...
  local code=$1 pat=$2; shift 2
  "$@" > "$tmp/out.txt" 2>&1; local rc=$?
  [ "$rc" -eq "$code" ] || { cat "$tmp/out.txt"; fail "expected exit $code, got $rc: $*"; }
  grep -q -- "$pat" "$tmp/out.txt" || { cat "$tmp/out.txt"; fail "expected '$pat' in the output of $*"; }
}
"$caisson" run "$demo" --steps 1 --checkpoint-every 1 --out "$tmp/probe" > "$tmp/probe.txt" 2>&1; rc=$?
if [ "$rc" -ne 0 ]; then
  [ "$rc" -eq 4 ] && grep -q "without HDF5" "$tmp/probe.txt" && { echo "built without HDF5: exit 4 checked, rest skipped"; exit 0; }
  cat "$tmp/probe.txt"; fail "probe run (exit $rc)"
fi
set -e
"$caisson" run "$demo" --steps 57 --set output.every_steps=10 --out "$tmp/straight"
"$caisson" run "$demo" --steps 40 --set output.every_steps=10 --checkpoint-every 10 --out "$tmp/first"
ls "$tmp/first/checkpoints"
[ "$(ls "$tmp/first/checkpoints"/step_*.h5 | wc -l)" -eq 2 ] || fail "expected the last two checkpoints"
test -s "$tmp/first/checkpoints/step_30.h5" && test -s "$tmp/first/checkpoints/step_40.h5"
cat "$tmp/first/checkpoints/checkpoints.log"
"$caisson" run "$demo" --steps 57 --set output.every_steps=10 --restart "$tmp/first/checkpoints/step_30.h5" \
  --checkpoint-every 25 --out "$tmp/second"
cmp "$tmp/straight/monitors.csv" "$tmp/second/monitors.csv" || fail "monitors.csv differs after the restart"
cmp "$tmp/straight/steering.csv" "$tmp/second/steering.csv" || fail "steering.csv differs after the restart"
# Half storage: the stochastic rounding's bits come from (cell, population, step) and the checkpoint keeps the binary16
# values exactly (as floats), so a restarted half run continues bit for bit too (and differs from the double run).
"$caisson" run "$demo" --precision half --steps 57 --set output.every_steps=10 --out "$tmp/hstraight" > /dev/null
"$caisson" run "$demo" --precision half --steps 40 --set output.every_steps=10 --checkpoint-every 10 --out "$tmp/hfirst" \
  > /dev/null
"$caisson" run "$demo" --precision half --steps 57 --set output.every_steps=10 \
  --restart "$tmp/hfirst/checkpoints/step_30.h5" --out "$tmp/hsecond" > /dev/null
cmp "$tmp/hstraight/monitors.csv" "$tmp/hsecond/monitors.csv" || fail "half: monitors.csv differs after the restart"
! cmp -s "$tmp/hstraight/monitors.csv" "$tmp/straight/monitors.csv" || fail "half: the same monitors as double"
test -s "$tmp/second/checkpoints/step_50.h5"
set +e
"$caisson" run "$pois" --steps 10 --checkpoint-every 10 --out "$tmp/pois"
expect_exit 2 "step_10.h5: checkpoint of 1 x 16 x 1 cells" \
  "$caisson" run "$demo" --steps 57 --restart "$tmp/pois/checkpoints/step_10.h5" --out "$tmp/bad1"
head -c 20000 "$tmp/first/checkpoints/step_40.h5" > "$tmp/cut.h5"
expect_exit 2 "cut.h5: not a readable HDF5 checkpoint (truncated" \
  "$caisson" run "$demo" --steps 57 --restart "$tmp/cut.h5" --out "$tmp/bad2"
expect_exit 2 "must be larger" "$caisson" run "$demo" --steps 30 --restart "$tmp/first/checkpoints/step_40.h5" --out "$tmp/bad3"
expect_exit 2 "precision" \
  "$caisson" run "$demo" --steps 57 --precision float --restart "$tmp/first/checkpoints/step_40.h5" --out "$tmp/bad4"
# Grain scenes: the small bucket with its bed (345 grains), with the wall fixed and with the wall free (loaded with
# 0.05 N). 60 steps straight, and 30 + checkpoint + restart + 30: monitors, steering, per-grain state and summary
# byte for byte.
small="$src/data/scenes/bucket_small.toml"
set -e
for variant in fixed free; do
  sets=(--set output.every_s=0.001)
  [ "$variant" = free ] && sets+=(--set wall.mode=free --set wall.force_N=0.05)
  "$caisson" run "$small" --steps 60 "${sets[@]}" --out "$tmp/g_$variant" > /dev/null 2>&1
  "$caisson" run "$small" --steps 30 "${sets[@]}" --checkpoint-every 30 --out "$tmp/g1_$variant" > /dev/null 2>&1
  test -s "$tmp/g1_$variant/checkpoints/step_30.h5"
  cat "$tmp/g1_$variant/checkpoints/checkpoints.log"
  "$caisson" run "$small" --steps 60 "${sets[@]}" --restart "$tmp/g1_$variant/checkpoints/step_30.h5" \
    --out "$tmp/g2_$variant" > /dev/null 2>&1
  for f in monitors.csv steering.csv particles.csv summary.toml; do
    cmp "$tmp/g_$variant/$f" "$tmp/g2_$variant/$f" || fail "$variant wall: $f differs after the restart"
  done
  [ "$(wc -l < "$tmp/g2_$variant/particles.csv")" -eq 346 ] || fail "$variant wall: particles.csv has not 345 grains"
done
set +e
# a checkpoint of the fixed wall does not continue the free one (exit 2, nothing left behind)
expect_exit 2 "box 0 is fixed along z, in this system free" \
  "$caisson" run "$small" --steps 60 --set wall.mode=free --restart "$tmp/g1_fixed/checkpoints/step_30.h5" --out "$tmp/bad5"
for d in bad1 bad2 bad3 bad4 bad5; do [ ! -e "$tmp/$d" ] || fail "$d was created"; done
ls "$tmp" | grep -q partial && fail "a partial run directory was left behind"
echo "cli checkpoint checks passed"
