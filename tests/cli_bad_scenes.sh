#!/usr/bin/env bash
# Each kind of bad input: exit code 2 and one line naming the file, key and problem; no run directory left.
set -u
caisson=$1; src=$2
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail=0
expect() {  # expect CODE PATTERN -- args...
  local code=$1 pat=$2; shift 3
  out=$("$caisson" "$@" 2>&1); rc=$?
  if [ "$rc" != "$code" ] || ! grep -qE "$pat" <<<"$out"; then
    echo "FAIL: caisson $* -> rc $rc (want $code), output: $out"; fail=1
  else
    echo "ok: rc $rc: $(head -1 <<<"$out")"
  fi
}
good=$src/data/scenes/poiseuille.toml
sed 's/^tau = 0.8/tau = 0.8\ntua = 1/' "$good" > "$tmp/unknown.toml"
expect 2 "unknown.toml:[0-9]+: resolution.tua: unknown key" -- run "$tmp/unknown.toml" --out "$tmp/r1"
sed 's/^density_kg_m3 = 1000.0/density_kg_m3 = "heavy"/' "$good" > "$tmp/type.toml"
expect 2 "type.toml:[0-9]+: fluid.density_kg_m3: expected a number" -- run "$tmp/type.toml" --out "$tmp/r2"
grep -v kinematic_viscosity "$good" > "$tmp/missing.toml"
expect 2 "fluid.kinematic_viscosity_m2_s: missing key" -- info "$tmp/missing.toml"
expect 2 "resolution.tau: must be above 0.5" -- run "$good" --set resolution.tau=0.5 --out "$tmp/r3"
expect 2 "Mach number" -- info "$good" --set fluid.initial_velocity_m_s=[0.2,0,0]
printf '[[obstacle]]\nmin_m = [0, 0, 0]\nmax_m = [0.002, 0.001, 0.001]\n' | cat "$good" - > "$tmp/box.toml"
expect 2 "obstacle\[0\].max_m: point .* outside the domain" -- run "$tmp/box.toml" --out "$tmp/r4"
expect 2 "cannot open the scene file" -- run "$tmp/nonexistent.toml"
expect 2 "expected cpu or cuda" -- run "$good" --backend quantum --out "$tmp/r5"
for d in r1 r2 r3 r4 r5; do
  if ls -d "$tmp/$d"* >/dev/null 2>&1; then echo "FAIL: a failed start left $tmp/$d behind"; fail=1; fi
done
# an existing run directory is never overwritten without --force
mkdir -p "$tmp/existing"; echo keep > "$tmp/existing/precious.txt"
expect 2 "exists; pass --force" -- run "$good" --steps 10 --out "$tmp/existing"
[ "$(cat "$tmp/existing/precious.txt")" = keep ] || { echo "FAIL: existing run directory was touched"; fail=1; }
exit $fail
