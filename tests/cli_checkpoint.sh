#!/usr/bin/env bash
# caisson run --checkpoint-every / --restart: a run stopped at a checkpoint and restarted writes the same
# monitors.csv and steering.csv, byte for byte, as the run that never stopped; only the last two checkpoints are
# kept; a checkpoint of another scene, a truncated one and an end step not after the checkpoint give exit 2 with
# one line naming the file, and leave no run directory behind.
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
for d in bad1 bad2 bad3 bad4; do [ ! -e "$tmp/$d" ] || fail "$d was created"; done
ls "$tmp" | grep -q partial && fail "a partial run directory was left behind"
echo "cli checkpoint checks passed"
