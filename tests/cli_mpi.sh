#!/usr/bin/env bash
# caisson run under mpirun: the monitors of 1, 2 and 4 ranks against the plain run (within 1e-12 relative: the
# sums over cells are added per rank, then over the ranks), the run directory written once by rank 0 (the layout
# of a plain run), checkpoints one file per rank and a restart on the same rank count continuing byte for byte,
# a restart on another rank count and more ranks than cells refused with exit 2.
set -u
caisson=$1; src=$2; mpirun=$3
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fluid="$src/data/scenes/bucket_fluid.toml"; small="$src/data/scenes/bucket_small.toml"
pois="$src/data/scenes/poiseuille.toml"
fail() { echo "FAIL: $*"; exit 1; }
same_monitors() {  # a.csv b.csv: every number within 1e-12 relative, the same rows and columns
  /usr/bin/python3 - "$1" "$2" <<'PY' || fail "monitors differ: $1 $2"
import csv, math, sys
a = list(csv.reader(open(sys.argv[1]))); b = list(csv.reader(open(sys.argv[2])))
assert a[0] == b[0] and len(a) == len(b), "header or row count"
worst = 0.0
for ra, rb in zip(a[1:], b[1:]):
    for x, y in zip(ra, rb):
        x, y = float(x), float(y)
        if math.isnan(x) and math.isnan(y): continue
        s = max(abs(x), abs(y))
        worst = max(worst, abs(x - y) / s if s else 0.0)
print(f"  {len(a) - 1} rows, worst relative difference {worst:.3g}")
assert worst <= 1e-12, worst
PY
}
set -e
"$caisson" run "$fluid" --steps 60 --set output.every_steps=10 --out "$tmp/plain" > /dev/null 2>&1
for np in 1 2 4; do
  $mpirun -np $np "$caisson" run "$fluid" --steps 60 --set output.every_steps=10 --out "$tmp/np$np" > "$tmp/np$np.txt" 2>&1 \
    || { cat "$tmp/np$np.txt"; fail "mpirun -np $np"; }
  echo "np $np: $(ls "$tmp/np$np" | tr '\n' ' ')"
  same_monitors "$tmp/plain/monitors.csv" "$tmp/np$np/monitors.csv"
  [ "$(ls "$tmp/np$np")" = "$(ls "$tmp/plain")" ] || fail "np $np: the run directory holds other files than the plain run's"
  cmp "$tmp/plain/scene.toml" "$tmp/np$np/scene.toml" || fail "np $np: scene.toml"
  [ "$np" -eq 1 ] || grep -q "^ranks = $np$" "$tmp/np$np/run_info.toml" || fail "np $np: run_info.toml has no ranks"
done
[ -z "$(ls -d "$tmp"/*.partial-* 2>/dev/null)" ] || fail "a temporary run directory was left behind"
# With one rank the run is the plain run: bit for bit.
cmp "$tmp/plain/monitors.csv" "$tmp/np1/monitors.csv" || fail "np 1 monitors.csv differs from the plain run's"

# The grains distributed by slab (each rank owns those of its slab), gathered for the outputs in global id order:
# monitors.csv within 1e-12, particles.csv (9 significant digits) the same text as the plain run's.
"$caisson" run "$small" --steps 20 --set output.every_s=0.0005 --out "$tmp/small" > /dev/null 2>&1
for np in 2 4; do
  $mpirun -np $np "$caisson" run "$small" --steps 20 --set output.every_s=0.0005 --out "$tmp/small$np" > "$tmp/s$np.txt" 2>&1 \
    || { cat "$tmp/s$np.txt"; fail "bucket_small on $np ranks"; }
  same_monitors "$tmp/small/monitors.csv" "$tmp/small$np/monitors.csv"
  test -s "$tmp/small$np/particles.csv" && test -s "$tmp/small$np/summary.toml"
  cmp "$tmp/small/particles.csv" "$tmp/small$np/particles.csv" || fail "bucket_small on $np ranks: particles.csv differs"
done

# Checkpoints: one file per rank, the last two steps kept; a restart on 2 ranks continues byte for byte.
if "$caisson" run "$fluid" --steps 1 --checkpoint-every 1 --out "$tmp/probe" > /dev/null 2>&1; then
  $mpirun -np 2 "$caisson" run "$fluid" --steps 57 --set output.every_steps=10 --out "$tmp/straight2" > /dev/null 2>&1
  $mpirun -np 2 "$caisson" run "$fluid" --steps 40 --set output.every_steps=10 --checkpoint-every 10 --out "$tmp/first2" \
    > /dev/null 2>&1
  ls "$tmp/first2/checkpoints"
  for f in step_30.h5 step_30.rank1.h5 step_40.h5 step_40.rank1.h5; do test -s "$tmp/first2/checkpoints/$f" || fail "no $f"; done
  [ "$(ls "$tmp/first2/checkpoints"/*.h5 | wc -l)" -eq 4 ] || fail "expected the last two checkpoints of each rank"
  $mpirun -np 2 "$caisson" run "$fluid" --steps 57 --set output.every_steps=10 \
    --restart "$tmp/first2/checkpoints/step_30.h5" --out "$tmp/second2" > "$tmp/r2.txt" 2>&1 || { cat "$tmp/r2.txt"; fail "restart"; }
  cmp "$tmp/straight2/monitors.csv" "$tmp/second2/monitors.csv" || fail "monitors.csv differs after the 2-rank restart"
  set +e
  "$caisson" run "$fluid" --steps 57 --restart "$tmp/first2/checkpoints/step_30.h5" --out "$tmp/bad" > "$tmp/bad.txt" 2>&1
  rc=$?
  set -e
  [ "$rc" -eq 2 ] && grep -q "rank 0 of 2 ranks; this run has 1 rank" "$tmp/bad.txt" || { cat "$tmp/bad.txt"; fail "restart on 1 rank: exit $rc"; }
  [ ! -e "$tmp/bad" ] || fail "a refused restart left a run directory"
  # With grains: each rank's checkpoint holds the grains it owns (with their global ids and contact history); the
  # 2-rank restart continues byte for byte (monitors.csv and particles.csv).
  $mpirun -np 2 "$caisson" run "$small" --steps 24 --set output.every_s=0.0005 --out "$tmp/gstraight" > /dev/null 2>&1
  $mpirun -np 2 "$caisson" run "$small" --steps 12 --set output.every_s=0.0005 --checkpoint-every 6 --out "$tmp/gfirst" \
    > /dev/null 2>&1
  $mpirun -np 2 "$caisson" run "$small" --steps 24 --set output.every_s=0.0005 \
    --restart "$tmp/gfirst/checkpoints/step_12.h5" --out "$tmp/gsecond" > "$tmp/g2.txt" 2>&1 || { cat "$tmp/g2.txt"; fail "grain restart"; }
  cmp "$tmp/gstraight/monitors.csv" "$tmp/gsecond/monitors.csv" || fail "bucket_small: monitors.csv differs after the 2-rank restart"
  cmp "$tmp/gstraight/particles.csv" "$tmp/gsecond/particles.csv" || fail "bucket_small: particles.csv differs after the 2-rank restart"
  test -s "$tmp/gfirst/checkpoints/step_12.rank1.h5" || fail "no rank 1 checkpoint with grains"
else
  echo "built without HDF5: the checkpoint part skipped"
fi

# More ranks than cells along x (poiseuille: 1 x 16 x 1 cells): exit 2 naming the problem.
set +e
$mpirun -np 2 "$caisson" run "$pois" --steps 5 --out "$tmp/pois" > "$tmp/pois.txt" 2>&1
rc=$?
set -e
[ "$rc" -eq 2 ] && grep -q "2 ranks but only 1 cells along x" "$tmp/pois.txt" || { cat "$tmp/pois.txt"; fail "np 2 on 1 cell: exit $rc"; }
[ ! -e "$tmp/pois" ] || fail "the refused run left a run directory"
echo "cli_mpi: all checks passed"
