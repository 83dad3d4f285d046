#!/bin/bash
# Catalyst under mpirun: one piece per rank. tests/catalyst/mpi_pieces.py on the small coupled scene (24 x 8 x 40
# cells, 345 grains), 20 steps, every 10, first in one process, then on 2 ranks (oversubscribed) under one virtual
# X server. The pipeline checks on every rank that its fluid piece is its x-slab with the global grid as whole
# extent, that the pieces' points add up to the single run's and the grains to the DEM's count (each id once), and
# stops the run (exit 2) when not. Here: the same figures again from what each rank wrote, the contacts and the wall
# against the single run, rank 0's composited image (not blank, Viridis over the slice) against the single run's;
# then a pipeline whose check must fail (a wrong grain count: exit 2 on both ranks, which stop together), one that
# fails on rank 1 alone (exit 2: rank 1 ends both after a wait), and mpirun without a display
# (exit 2, one line from caisson; Open MPI adds its MPI_Abort notice). Also on 2 ranks with every grain on every
# rank (CAISSON_MPI_REPLICATED_GRAINS=1, the scheme of --backend cuda): rank 0 gives them all.
set -u
CAISSON=$1 SRC=$2 WORK=$3 MPIRUN=$4
CHECK="/usr/bin/python3 $SRC/tests/catalyst/check_png.py"
SCENE="$SRC/tests/catalyst/small_coupled.toml"
PIPE="$SRC/tests/catalyst/mpi_pieces.py"
fail() { echo "FAIL: $*"; exit 1; }
. "$SRC/tests/catalyst/xretry.sh"
# Each 2-rank run takes 5-25 s; 120 s stops one that hangs (xretry.sh says why none should, and retries it).
xvfb() { xvfb_run timeout -s TERM -k 15 120 "$@"; }
export CAISSON_TEST_GRID="24 8 40" OMP_NUM_THREADS=1 OMP_WAIT_POLICY=PASSIVE
rm -rf "$WORK" && mkdir -p "$WORK"

# 1. One process.
run_logged "$WORK/single.log" xvfb "$CAISSON" run "$SCENE" --steps 20 --out "$WORK/single" --force \
  --catalyst "$PIPE" --catalyst-every 10
grep -E '^(catalyst|mpi_pieces):' "$WORK/single.log"
[ $rc -eq 0 ] || { tail -30 "$WORK/single.log"; fail "single run exited $rc"; }
[ -s "$WORK/single/pieces/rank0.jsonl" ] || fail "the single run wrote no pieces/rank0.jsonl"
read -r POINTS GRAINS < <(/usr/bin/python3 -c '
import json, sys
r = [json.loads(l) for l in open(sys.argv[1])][-1]
print(r["fluid_points"], r["grains"])' "$WORK/single/pieces/rank0.jsonl")
echo "single run: $POINTS fluid points, $GRAINS grains"
[ "$POINTS" = 7680 ] || fail "single run: $POINTS fluid points, expected 24 x 8 x 40 = 7680"
[ "$GRAINS" = 345 ] || fail "single run: $GRAINS grains, expected the bed's 345"

# 2. Two ranks under one virtual X server.
run_logged "$WORK/mpi.log" xvfb env CAISSON_TEST_POINTS=$POINTS CAISSON_TEST_GRAINS=$GRAINS \
  $MPIRUN -np 2 "$CAISSON" run "$SCENE" --steps 20 --out "$WORK/mpi" --force --catalyst "$PIPE" --catalyst-every 10
grep -E '^(catalyst|mpi_pieces|caisson):' "$WORK/mpi.log"
[ $rc -eq 0 ] || { tail -40 "$WORK/mpi.log"; fail "mpirun -np 2 exited $rc"; }
grep -q 'catalyst: 3 calls, 3 active' "$WORK/mpi.log" || fail "expected 3 co-processing calls (steps 0, 10, 20)"
/usr/bin/python3 - "$WORK/single/pieces/rank0.jsonl" "$WORK/mpi/pieces" <<'PY' || fail "the pieces do not add up to the single run"
import json, sys
single = {r["step"]: r for r in map(json.loads, open(sys.argv[1]))}
ranks = [[json.loads(l) for l in open("%s/rank%d.jsonl" % (sys.argv[2], k))] for k in (0, 1)]
bad = []
for rows in zip(*ranks):
    step = rows[0]["step"]
    s = single[step]
    ids = sorted(i for r in rows for i in r["ids"])
    pts, grains, contacts = (sum(r[k] for r in rows) for k in ("fluid_points", "grains", "contacts"))
    print("step %d: extents %s and %s (whole %s); fluid points %s = %d (single %d); grains %s = %d (single %d); "
          "contacts %s = %d (single %d); wall cells %s (single %d)"
          % (step, rows[0]["extent"], rows[1]["extent"], rows[0]["whole_extent"],
             " + ".join(str(r["fluid_points"]) for r in rows), pts, s["fluid_points"],
             " + ".join(str(r["grains"]) for r in rows), grains, s["grains"],
             " + ".join(str(r["contacts"]) for r in rows), contacts, s["contacts"],
             [r["bucket_cells"] for r in rows], s["bucket_cells"]))
    if [r["extent"] for r in rows] != [[0, 11, 0, 7, 0, 39], [12, 23, 0, 7, 0, 39]]:
        bad.append("step %d: extents %s" % (step, [r["extent"] for r in rows]))
    if any(r["whole_extent"] != [0, 23, 0, 7, 0, 39] for r in rows):
        bad.append("step %d: whole extents %s" % (step, [r["whole_extent"] for r in rows]))
    if pts != s["fluid_points"] or grains != s["grains"] or ids != list(range(s["grains"])):
        bad.append("step %d: points %d, grains %d, ids each once: %s" % (step, pts, grains, ids == list(range(s["grains"]))))
    if min(r["grains"] for r in rows) == 0:
        bad.append("step %d: a rank has no grains (the bed spans both slabs)" % step)
    if step == 0 and contacts != s["contacts"]:  # the same state at step 0: the same contacts
        bad.append("step 0: %d contacts over the ranks, the single run %d" % (contacts, s["contacts"]))
    if [r["bucket_cells"] for r in rows] != [s["bucket_cells"], 0] or s["bucket_cells"] == 0:
        bad.append("step %d: wall cells %s" % (step, [r["bucket_cells"] for r in rows]))
    if any(r["problems"] for r in rows):
        bad.append("step %d: problems %s" % (step, [r["problems"] for r in rows]))
print("\n".join(bad) if bad else "pieces: every step adds up")
sys.exit(1 if bad else 0)
PY

# 3. Rank 0's image: there, not blank, Viridis over the slice, and the single run's picture (the composited slabs
#    leave one cell spacing between them, see catalyst/README.md).
for step in 000000 000010 000020; do
  [ -s "$WORK/mpi/images/mpi_pieces_$step.png" ] || fail "mpirun: no images/mpi_pieces_$step.png"
done
ls "$WORK/mpi/images" | grep -qv '^mpi_pieces_0000[012]0\.png$' && fail "mpirun: unexpected files in images/: $(ls "$WORK/mpi/images")"
$CHECK "$WORK/mpi/images/mpi_pieces_000020.png" --size 800 500 --crop 1.0 --cmap viridis:0.15:0.3 \
  || fail "mpirun: images/mpi_pieces_000020.png"
/usr/bin/python3 - "$WORK/single/images/mpi_pieces_000020.png" "$WORK/mpi/images/mpi_pieces_000020.png" <<'PY' || fail "the 2-rank image differs from the single run's"
import sys
import numpy as np
from PIL import Image
a, b = (np.asarray(Image.open(f).convert("RGB")).astype(float) for f in sys.argv[1:3])
bg = np.array([0.32, 0.34, 0.43]) * 255
content = lambda x: (np.abs(x - bg).sum(axis=2) > 30).mean()
changed = (np.abs(a - b).sum(axis=2) > 30).mean()
print("image at step 20: %.1f%% of the pixels are the slice (single run %.1f%%); %.2f%% differ from the single run "
      "by more than 30 (tolerance 5%%)" % (100 * content(b), 100 * content(a), 100 * changed))
# Rank 1's slab missing would leave about half of the slice background.
sys.exit(0 if changed < 0.05 and content(b) > 0.2 and content(b) > 0.9 * content(a) else 1)
PY

# 3b. Every grain on every rank (the scheme of --backend cuda, here on the CPU): rank 0 gives them all, with their
#     contacts; the fluid pieces as before.
run_logged "$WORK/mpi_repl.log" xvfb env CAISSON_TEST_POINTS=$POINTS CAISSON_TEST_GRAINS=$GRAINS \
  CAISSON_MPI_REPLICATED_GRAINS=1 $MPIRUN -np 2 "$CAISSON" run "$SCENE" --steps 10 --out "$WORK/mpi_repl" --force \
  --catalyst "$PIPE" --catalyst-every 10
[ $rc -eq 0 ] || { grep -v WARN "$WORK/mpi_repl.log" | tail -30; fail "replicated grains: mpirun -np 2 exited $rc"; }
/usr/bin/python3 - "$WORK/single/pieces/rank0.jsonl" "$WORK/mpi_repl/pieces" <<'PY' || fail "replicated grains: the pieces are wrong"
import json, sys
single = {r["step"]: r for r in map(json.loads, open(sys.argv[1]))}
rows = [json.loads(open("%s/rank%d.jsonl" % (sys.argv[2], k)).readlines()[0]) for k in (0, 1)]
s = single[rows[0]["step"]]
g, c = [r["grains"] for r in rows], [r["contacts"] for r in rows]
print("replicated grains, step %d: grains %s, contacts %s (single %d, %d)" % (rows[0]["step"], g, c, s["grains"], s["contacts"]))
sys.exit(0 if g == [s["grains"], 0] and c == [s["contacts"], 0] and not any(r["problems"] for r in rows) else 1)
PY

# 4. The check can fail: told the DEM has 344 grains, the pipeline raises on both ranks and the run exits 2. Each rank's
#    output goes to a file of its own (--output-filename): in one stream the two tracebacks interleave, and Python
#    writes a traceback's last line in pieces (seen in CI: "RuntimeError" of one rank, then the other's line).
rm -rf "$WORK/mpi_wrong_out"
run_logged "$WORK/mpi_wrong.log" xvfb env CAISSON_TEST_POINTS=$POINTS CAISSON_TEST_GRAINS=344 \
  $MPIRUN --output-filename "$WORK/mpi_wrong_out" -np 2 "$CAISSON" run "$SCENE" --steps 10 --out "$WORK/mpi_wrong" \
  --force --catalyst "$PIPE" --catalyst-every 10
[ $rc -eq 2 ] || { tail -20 "$WORK/mpi_wrong.log"; fail "a failing check under mpirun exited $rc, expected 2"; }
grep -q 'grains over the ranks 345, the DEM has 344' "$WORK"/mpi_wrong_out/*/rank.0/stdout \
  || fail "the failing check's message is missing from rank 0's output"
for r in 0 1; do
  grep -q 'RuntimeError: mpi_pieces: 1 problem(s) over the ranks at step 0' "$WORK"/mpi_wrong_out/*/rank.$r/stderr \
    || { cat "$WORK"/mpi_wrong_out/*/rank.$r/stderr; fail "a failing check: rank $r did not raise"; }
done
echo "a wrong grain count: exit 2, both ranks raised"

# 4b. A pipeline that fails on rank 1 alone, after its own collectives: rank 0 then renders (a collective) that rank 1
#     left, so rank 1 waits CAISSON_MPI_FAILURE_WAIT_S for the agreement and ends both ranks with exit 2, naming the
#     partial run directory; at the initial state (the load) the same. Rank 0 is never left waiting.
for at in 0 10; do
  rm -rf "$WORK/mpi_alone${at}_out"
  run_logged "$WORK/mpi_alone$at.log" xvfb env CAISSON_TEST_FAIL_ALONE="1 $at" CAISSON_MPI_FAILURE_WAIT_S=4 \
    $MPIRUN --output-filename "$WORK/mpi_alone${at}_out" -np 2 "$CAISSON" run "$SCENE" --steps 20 \
    --out "$WORK/mpi_alone$at" --force --catalyst "$PIPE" --catalyst-every 10
  err=$(cat "$WORK"/mpi_alone${at}_out/*/rank.1/stderr 2>/dev/null)
  [ $rc -eq 2 ] || { tail -20 "$WORK/mpi_alone$at.log"; fail "rank 1 failing alone at step $at exited $rc, expected 2"; }
  grep -q "RuntimeError: mpi_pieces: rank 1 fails alone at step $at" <<< "$err" \
    || { echo "$err" | tail -20; fail "rank 1 failing alone at step $at: its error is missing"; }
  grep -q '^caisson: rank 1: after this rank.s failure the other ranks did not reach the agreement within 4 s' <<< "$err" \
    || { echo "$err" | tail -20; fail "rank 1 failing alone at step $at: no line of its wait"; }
  if [ $at = 10 ]; then
    grep -q "the outputs so far are in $WORK/mpi_alone10.partial-" <<< "$err" \
      && ls "$WORK"/mpi_alone10.partial-*/monitors.csv > /dev/null || fail "rank 1 failing alone: the outputs are not named"
  fi
  echo "rank 1 failing alone at step $at: exit 2, $(grep -o 'within 4 s.*' <<< "$err" | head -1)"
done

# 5. No display under mpirun: exit 2 and one line (rank 0's).
env -u DISPLAY $MPIRUN -np 2 "$CAISSON" run "$SCENE" --steps 10 --out "$WORK/nodisplay" --force --catalyst "$PIPE" \
  > "$WORK/nodisplay.log" 2>&1
rc=$?
[ $rc -eq 2 ] || { cat "$WORK/nodisplay.log"; fail "mpirun without DISPLAY exited $rc, expected 2"; }
[ "$(grep -c '^caisson:' "$WORK/nodisplay.log")" = 1 ] \
  && grep -q '^caisson: --catalyst under mpirun (2 ranks): rendering needs an X display' "$WORK/nodisplay.log" \
  && grep -q 'xvfb-run -a -s "-ac -noreset .*" mpirun -np 2 caisson run' "$WORK/nodisplay.log" \
  || { cat "$WORK/nodisplay.log"; fail "mpirun without DISPLAY: expected one line of error from caisson"; }
[ -e "$WORK/nodisplay" ] && fail "mpirun without DISPLAY left a run directory"
echo "no display under mpirun: exit 2, $(grep '^caisson:' "$WORK/nodisplay.log")"
echo "catalyst under mpirun: OK"
