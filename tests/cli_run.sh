#!/usr/bin/env bash
# A run writes scene.toml, monitors.csv (header and rows in SI) and steering.csv; mass is conserved in a
# closed periodic channel; `info` prints both unit systems; --force replaces a run directory.
set -eu
caisson=$1; src=$2
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
"$caisson" info "$src/data/scenes/demo.toml" | tee "$tmp/info.txt"
grep -q "tau 0.502827" "$tmp/info.txt"      # acoustic scaling from the paper's grid (data/scenes/demo.toml)
grep -q "particles    from the bed file" "$tmp/info.txt"
grep -q "12 per fluid step\|2 per fluid step" "$tmp/info.txt"
grep -q "bytes/cell" "$tmp/info.txt"
"$caisson" run "$src/data/scenes/poiseuille.toml" --steps 400 --out "$tmp/run"
for f in scene.toml monitors.csv steering.csv; do test -s "$tmp/run/$f"; done
head -1 "$tmp/run/monitors.csv" | grep -q "^step,time_s,dP_Pa,embedment_m,mean_contact_force_N,mean_particle_speed_m_s,mean_hydro_force_N,max_displacement_m,piping"
rows=$(($(wc -l < "$tmp/run/monitors.csv") - 1))
[ "$rows" -eq 2 ] || { echo "expected 2 monitor rows (steps 0 and 400... every 500), got $rows"; exit 1; }
# the resolved scene runs again unchanged
"$caisson" run "$tmp/run/scene.toml" --steps 20 --out "$tmp/run2"
"$caisson" run "$src/data/scenes/poiseuille.toml" --steps 1000 --out "$tmp/run" --force
rows=$(($(wc -l < "$tmp/run/monitors.csv") - 1))
[ "$rows" -eq 3 ] || { echo "expected 3 monitor rows (0, 500, 1000), got $rows"; exit 1; }
# mass (column 10) is conserved to round-off in the closed, periodic channel
awk -F, 'NR==2{m0=$10} NR>2{d=($10-m0)/m0; if (d<0) d=-d; if (d>1e-12) {print "mass drift " d; exit 1}}' "$tmp/run/monitors.csv"
"$caisson" validate --list | grep -q poiseuille
echo "cli run checks passed"
