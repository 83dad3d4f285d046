#!/bin/bash
# A pipeline that fails at step 100: the Python error on stderr, exit 2, the run directory kept with its
# monitors up to step 100 and the images written before. A script that does not load: exit 2 at once.
# --catalyst with neither a display nor xvfb-run: exit 4 with one clear line.
set -u
CAISSON=$1 SRC=$2 WORK=$3
rm -rf "$WORK" && mkdir -p "$WORK"
fail() { echo "FAIL: $*"; exit 1; }

. "$SRC/tests/catalyst/xretry.sh"
run_logged "$WORK/run.log" "$CAISSON" run "$SRC/tests/catalyst/small_bucket.toml" --steps 300 --out "$WORK/run" --force \
  --catalyst "$SRC/tests/catalyst/failing_pipeline.py" --catalyst-every 50
grep -v '^\[' "$WORK/run.log" | grep -v WARN | tail -6
[ $rc -eq 2 ] || fail "exit $rc, expected 2"
grep -q 'RuntimeError: deliberate failure in the test pipeline at step 100' "$WORK/run.log" || fail "the Python error is not shown"
grep -q 'the run stopped at step 100' "$WORK/run.log" || fail "no word of where the run stopped"
[ -d "$WORK/run" ] || fail "the run directory was not kept"
for f in scene.toml monitors.csv steering.csv images/failing_000000.png images/failing_000050.png; do
  [ -s "$WORK/run/$f" ] || fail "$f missing from the kept run directory"
done
[ -e "$WORK/run/images/failing_000100.png" ] && fail "an image of the failed step"
last=$(tail -1 "$WORK/run/monitors.csv" | cut -d, -f1)
[ "$last" = 100 ] || fail "monitors.csv ends at step $last, expected 100"

printf 'from paraview import catalyst\noptions = catalyst.Options(\n' > "$WORK/syntax_error.py"
run_logged "$WORK/run2.log" "$CAISSON" run "$SRC/tests/catalyst/small_bucket.toml" --steps 100 --out "$WORK/run2" --force \
  --catalyst "$WORK/syntax_error.py"
[ $rc -eq 2 ] || fail "syntax error: exit $rc, expected 2"
grep -q 'SyntaxError' "$WORK/run2.log" || fail "syntax error: the Python error is not shown"

env -u DISPLAY PATH=/nonexistent "$CAISSON" run "$SRC/tests/catalyst/small_bucket.toml" --steps 10 --out "$WORK/run3" \
  --catalyst "$SRC/pipelines/pressure_field.py" > "$WORK/run3.log" 2>&1
rc=$?
cat "$WORK/run3.log"
[ $rc -eq 4 ] || fail "no display, no xvfb-run: exit $rc, expected 4"
grep -q 'xvfb-run is not installed' "$WORK/run3.log" || fail "no clear line about the display"
[ -e "$WORK/run3" ] && fail "a run directory without a run"
echo "catalyst errors: OK"
