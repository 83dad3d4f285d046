#!/bin/bash
# Both pipelines in situ on the demo scene (200 steps, every 100), DISPLAY unset so that caisson starts
# xvfb-run itself; each PNG checked for content and its colour maps; extracts replayed in pvbatch and the
# replayed images checked and compared with the in-situ ones.
set -u
CAISSON=$1 SRC=$2 WORK=$3
CHECK="/usr/bin/python3 $SRC/tests/catalyst/check_png.py"
rm -rf "$WORK" && mkdir -p "$WORK"
fail() { echo "FAIL: $*"; exit 1; }

. "$SRC/tests/catalyst/xretry.sh"
run_logged "$WORK/run.log" env -u DISPLAY CAISSON_CATALYST_EXTRACTS=1 "$CAISSON" run "$SRC/tests/catalyst/small_bucket.toml" \
  --steps 200 --out "$WORK/run" --force --catalyst "$SRC/pipelines/pressure_field.py" \
  --catalyst "$SRC/pipelines/piping_channels.py" --catalyst-every 100
grep -v '^\[' "$WORK/run.log" | grep -v 'WARN' | tail -8
[ $rc -eq 0 ] || fail "caisson run exited $rc"
grep -q 'rendering under .*xvfb-run -a -s "-ac -noreset' "$WORK/run.log" \
  || fail "no word that it rendered under xvfb-run, with a server that does not reset (-noreset)"
grep -q 'catalyst: 3 calls, 3 active' "$WORK/run.log" || fail "expected 3 co-processing calls (steps 0, 100, 200)"

for step in 000000 000100 000200; do
  for name in pressure piping; do [ -s "$WORK/run/images/${name}_$step.png" ] || fail "missing images/${name}_$step.png"; done
  for p in pressure_field piping_channels; do
    [ -s "$WORK/run/extracts/$p/fluid_$step.pvti" ] && [ -s "$WORK/run/extracts/$p/bucket_$step.pvtp" ] \
      || fail "extracts/$p/ misses step $step"
  done
done

# The developed flow (steps 100, 200): the pressure slice in Cool to Warm over a third of the picture,
# streamlines in Viridis; the speed slice in Plasma.
for step in 000100 000200; do
  $CHECK "$WORK/run/images/pressure_$step.png" --size 900 600 --cmap coolwarm:0.15:0.5 --cmap viridis:0.004:0.4 \
    || fail "pressure_$step.png"
  $CHECK "$WORK/run/images/piping_$step.png" --size 900 600 --cmap plasma:0.2:0.4 || fail "piping_$step.png"
done
# and not the other pipeline's map
$CHECK "$WORK/run/images/piping_000200.png" --size 900 600 --cmap coolwarm:0.25 > /dev/null \
  && fail "piping_000200.png passes as a pressure picture: the check cannot tell maps apart"

# The same scripts, unchanged, in pvbatch on the saved extracts.
for p in pressure_field piping_channels; do
  run_logged "$WORK/offline_$p.log" xvfb_run \
    pvbatch "$SRC/pipelines/$p.py" "$WORK/run" "$WORK/offline"
  [ $rc -eq 0 ] || { tail -20 "$WORK/offline_$p.log"; fail "pvbatch $p.py"; }
  grep "steps from" "$WORK/offline_$p.log"
done
for step in 000100 000200; do
  $CHECK "$WORK/offline/images/pressure_$step.png" --size 900 600 --cmap coolwarm:0.15:0.5 --cmap viridis:0.004:0.4 \
    || fail "offline pressure_$step.png"
  $CHECK "$WORK/offline/images/piping_$step.png" --size 900 600 --cmap plasma:0.2:0.4 || fail "offline piping_$step.png"
  for name in pressure piping; do
    /usr/bin/python3 - "$WORK/run/images/${name}_$step.png" "$WORK/offline/images/${name}_$step.png" <<'PY' || fail "offline ${name}_$step.png differs"
import sys
import numpy as np
from PIL import Image
a, b = (np.asarray(Image.open(f).convert("RGB")).astype(float) for f in sys.argv[1:3])
changed = (np.abs(a - b).sum(axis=2) > 30).mean()
print("%s vs offline: %.2f%% of pixels differ by more than 30 (tolerance 5%%)" % (sys.argv[1].split("/")[-1], 100 * changed))
sys.exit(0 if changed < 0.05 else 1)
PY
  done
done
echo "catalyst pipelines: OK"
