#!/bin/bash
# The grain pipelines (piping_channels, contact_network, hydrodynamic_forces) on a small coupled scene (356 grains).
#   insitu:  caisson runs them (100 steps, every 50), DISPLAY unset so that caisson starts xvfb-run itself; each
#            PNG checked for content and its colour maps (and that the maps tell the pictures apart); the
#            summary's overhead line; the extracts there.
#   offline: the same scripts, unchanged, in pvbatch on those extracts; the images checked and compared with the
#            in-situ ones; then piping_channels on a copy of the last step with grains under the wall tip marked
#            mobilised, which must ring them in white (ctest runs it after insitu, as a fixture).
set -u
CAISSON=$1 SRC=$2 WORK=$3 MODE=$4
CHECK="/usr/bin/python3 $SRC/tests/catalyst/check_png.py"
fail() { echo "FAIL: $*"; exit 1; }
PIPES="piping_channels contact_network hydrodynamic_forces"
. "$SRC/tests/catalyst/xretry.sh"

# piping: the speed slice in Plasma, the grains in Viridis (both scalar bars sit right of 0.72 of the width);
# contacts: the tubes in Inferno; hydro: the arrows in Viridis.
check_all() {  # DIR
  for step in 000050 000100; do
    $CHECK "$1/piping_$step.png" --size 900 600 --crop 0.72 --cmap plasma:0.2:0.4 --cmap viridis:0.02:0.3 \
      || fail "$1/piping_$step.png"
    $CHECK "$1/contacts_$step.png" --size 900 600 --cmap inferno:0.05:0.3 || fail "$1/contacts_$step.png"
    $CHECK "$1/hydro_$step.png" --size 900 600 --cmap viridis:0.01:0.4 || fail "$1/hydro_$step.png"
  done
}

if [ "$MODE" = offline ]; then
  [ -d "$WORK/run/extracts" ] || fail "no $WORK/run/extracts: the insitu test did not run or failed"
  rm -rf "$WORK/offline"
  for p in $PIPES; do
    run_logged "$WORK/offline_$p.log" xvfb_run \
      pvbatch "$SRC/pipelines/$p.py" "$WORK/run" "$WORK/offline"
    [ $rc -eq 0 ] || { tail -20 "$WORK/offline_$p.log"; fail "pvbatch $p.py"; }
    grep "steps from" "$WORK/offline_$p.log"
  done
  check_all "$WORK/offline/images"
  for step in 000050 000100; do
    for name in piping contacts hydro; do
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

  # The mobilised grains stand out: the same step with the grains under the wall tip marked mobilised (the wall
  # spans x 15..21 mm, its tip at z = 12 mm) shows them ringed in white; the unmarked picture has no such ring.
  M="$WORK/mobilised"
  rm -rf "$M" && mkdir -p "$M/extracts"
  cp -r "$WORK/run/extracts/piping_channels" "$M/extracts/"
  find "$M/extracts/piping_channels" -name '*_000000*' -prune -exec rm -rf {} + -o -name '*_000050*' -prune -exec rm -rf {} +
  /usr/bin/python3 "$SRC/tests/catalyst/mobilise_extract.py" "$M/extracts/piping_channels/particles_000100" 0.009 0.027 0.012 \
    || fail "could not mark grains mobilised"
  run_logged "$WORK/offline_mobilised.log" xvfb_run \
    pvbatch "$SRC/pipelines/piping_channels.py" "$M" "$M/out"
  [ $rc -eq 0 ] || { tail -20 "$WORK/offline_mobilised.log"; fail "pvbatch piping_channels.py on the marked extract"; }
  /usr/bin/python3 - "$WORK/offline/images/piping_000100.png" "$M/out/images/piping_000100.png" <<'PY' || fail "mobilised grains not ringed"
import sys
import numpy as np
from PIL import Image
def white(f):  # share of pure white pixels left of the scalar bars
    a = np.asarray(Image.open(f).convert("RGB")).astype(int)[:, : int(0.72 * 900)]
    return float((a.min(axis=2) >= 250).mean())
before, after = white(sys.argv[1]), white(sys.argv[2])
print("white rings: %.3f%% of pixels unmarked, %.3f%% with the grains under the tip mobilised (need < 0.1%% and > 0.4%%)"
      % (100 * before, 100 * after))
sys.exit(0 if before < 0.001 and after > 0.004 else 1)
PY
  echo "catalyst grain pipelines offline: OK"
  exit 0
fi
[ "$MODE" = insitu ] || fail "mode $MODE: expected insitu or offline"

rm -rf "$WORK" && mkdir -p "$WORK"
run_logged "$WORK/run.log" env -u DISPLAY CAISSON_CATALYST_EXTRACTS=1 "$CAISSON" run "$SRC/tests/catalyst/small_coupled.toml" \
  --steps 100 --out "$WORK/run" --force --catalyst "$SRC/pipelines/piping_channels.py" \
  --catalyst "$SRC/pipelines/contact_network.py" --catalyst "$SRC/pipelines/hydrodynamic_forces.py" --catalyst-every 50
grep '^catalyst:' "$WORK/run.log"
[ $rc -eq 0 ] || { tail -30 "$WORK/run.log"; fail "caisson run exited $rc"; }
grep -q 'catalyst: 3 calls, 3 active' "$WORK/run.log" || fail "expected 3 co-processing calls (steps 0, 50, 100)"
grep -q 'catalyst: channel particles prepared 3 times' "$WORK/run.log" || fail "the particles channel was not prepared on every call"
grep -q 'catalyst: channel contacts prepared 3 times' "$WORK/run.log" || fail "the contacts channel was not prepared on every call"
grep -Eq 'catalyst: the run between calls took [0-9.]+ ms per step \(100 steps\); one call per 1000 steps would add [0-9.]+%' \
  "$WORK/run.log" || fail "no overhead line in the summary"

extracts() {  # the channels each pipeline saves
  case $1 in
    piping_channels) echo "fluid.pvti bucket.pvtp particles.pvtp" ;;
    contact_network) echo "bucket.pvtp contacts.pvtp" ;;
    hydrodynamic_forces) echo "bucket.pvtp particles.pvtp" ;;
  esac
}
for step in 000000 000050 000100; do
  for name in piping contacts hydro; do [ -s "$WORK/run/images/${name}_$step.png" ] || fail "missing images/${name}_$step.png"; done
  for p in $PIPES; do
    for e in $(extracts $p); do
      [ -s "$WORK/run/extracts/$p/${e%%.*}_$step.${e#*.}" ] || fail "extracts/$p/ misses ${e%%.*} at step $step"
    done
  done
done

check_all "$WORK/run/images"
# and not each other's maps
$CHECK "$WORK/run/images/contacts_000100.png" --size 900 600 --cmap viridis:0.01:0.3 > /dev/null \
  && fail "contacts_000100.png passes as a Viridis picture: the check cannot tell maps apart"
$CHECK "$WORK/run/images/hydro_000100.png" --size 900 600 --cmap inferno:0.01:0.3 > /dev/null \
  && fail "hydro_000100.png passes as an Inferno picture: the check cannot tell maps apart"

echo "catalyst grain pipelines in situ: OK"
