#!/usr/bin/env bash
# The bucket end to end: a coarse C1 (2.2 cells per grain, the full seed bed) and the demo's first 0.2 s write the
# run directory with finite bucket monitors, particles.csv and summary.toml, and the pictures draw; a bed file of
# another scene, or none, is refused with exit 2 naming the problem; a grain scene writes checkpoints.
set -eu
caisson=$1; src=$2
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
expect_exit() {  # code, text on stderr, command...
  local code=$1 text=$2; shift 2
  set +e; "$@" > "$tmp/out.txt" 2> "$tmp/err.txt"; local rc=$?; set -e
  [ "$rc" -eq "$code" ] || { echo "expected exit $code, got $rc: $*"; cat "$tmp/err.txt"; exit 1; }
  grep -q "$text" "$tmp/err.txt" || { echo "stderr lacks '$text':"; cat "$tmp/err.txt"; exit 1; }
}
"$caisson" run "$src/data/scenes/c1.toml" --set resolution.particle_diameter_cells=2.2 --set run.time_s=0.1 \
  --set output.every_s=0.02 --out "$tmp/c1"
"$caisson" run "$src/data/scenes/demo.toml" --set run.time_s=0.2 --out "$tmp/demo"
for run in c1 demo; do
  d=$tmp/$run
  for f in scene.toml monitors.csv steering.csv particles.csv summary.toml; do test -s "$d/$f"; done
  # every bucket column is a finite number in every row (dP, embedment, contact force, speed, hydro force, displacement)
  awk -F, 'NR>1{for(c=3;c<=8;c++) if($c=="nan"||$c=="inf"||$c=="-inf"){print "column " c " not finite in row " NR; exit 1}}' "$d/monitors.csv"
  # the embedment is the seed's (the tip 18-19 mm under the bed surface)
  awk -F, 'NR==2{if($4<0.017||$4>0.020){print "embedment " $4; exit 1}}' "$d/monitors.csv"
  grep -q "detected = " "$d/summary.toml"
  /usr/bin/python3 "$src/solver/plots/plot_bucket.py" "$d"
  test -s "$d/images/dP_embedment.png"; test -s "$d/images/bed.png"
done
# every grain of the bed file is in particles.csv
nbed=$(grep -v '^#' "$src/data/scenes/seed_bed.csv" | tail -n +2 | wc -l)
[ "$(($(wc -l < "$tmp/c1/particles.csv") - 1))" -eq "$nbed" ] || { echo "c1: expected $nbed particles"; exit 1; }
# the suction draws: dP is positive at the end of the demo's first 0.2 s
awk -F, 'END{if(!($3>0)){print "dP at the end " $3; exit 1}}' "$tmp/demo/monitors.csv"
expect_exit 2 "outside the scene's" "$caisson" run "$src/data/scenes/c1.toml" --set resolution.particle_diameter_cells=2.2 \
  --set particles.diameter_min_m=1e-3 --set particles.diameter_max_m=2e-3 --set run.time_s=0.01 --out "$tmp/bad1"
expect_exit 2 "cannot open\|No such\|bed file" "$caisson" run "$src/data/scenes/c1.toml" --set particles.bed_file=missing.csv \
  --set resolution.particle_diameter_cells=2.2 --out "$tmp/bad2"
[ ! -e "$tmp/bad1" ] && [ ! -e "$tmp/bad2" ]
# checkpoints of a grain scene are written (they hold the grains since format version 2; tests/cli_checkpoint.sh
# checks the restart); without HDF5 the run is refused with exit 4
set +e; "$caisson" run "$src/data/scenes/demo.toml" --steps 10 --checkpoint-every 10 --out "$tmp/ckpt" > /dev/null \
  2> "$tmp/err.txt"; rc=$?; set -e
if [ "$rc" -eq 4 ]; then grep -q "without HDF5" "$tmp/err.txt"
else [ "$rc" -eq 0 ] && test -s "$tmp/ckpt/checkpoints/step_10.h5" || { echo "demo checkpoint: exit $rc"; cat "$tmp/err.txt"; exit 1; }
fi
echo "cli bucket checks passed"
