#!/usr/bin/env bash
# run_fuzz.sh FUZZER SOURCE_DIR scene|bed RUNS: the fuzzer on RUNS inputs, mutated from a seed corpus of the
# project's own scenes (data/scenes/*.toml, tests' scenes) or beds (the first rows of data/scenes/*.csv). Fails on
# any crash, sanitizer report, leak, timeout (10 s an input) or out-of-memory; prints libFuzzer's summary.
set -u
fuzzer=$1 src=$2 kind=$3 runs=${4:-100000}
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
mkdir -p "$work/corpus"
if [ "$kind" = scene ]; then
  cp "$src"/data/scenes/*.toml "$src"/tests/catalyst/*.toml "$src"/tests/gui/*.toml "$work/corpus/" 2>/dev/null
  max_len=16384
else
  for f in "$src"/data/scenes/*.csv; do head -c 3000 "$f" > "$work/corpus/$(basename "$f")"; done
  max_len=4096
fi
cd "$work"
"$fuzzer" -runs="$runs" -max_len=$max_len -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 corpus > log.txt 2>&1
rc=$?
grep -E "^#[0-9]+ +(DONE|INITED)|stat::number_of_executed_units|stat::peak_rss_mb|ERROR|SUMMARY|Done" log.txt | tail -8
if [ $rc -ne 0 ]; then tail -40 log.txt; ls crash-* leak-* timeout-* oom-* 2>/dev/null; exit 1; fi
n=$(grep -o "stat::number_of_executed_units: *[0-9]*" log.txt | grep -o "[0-9]*$")
[ "${n:-0}" -ge "$runs" ] || { echo "only ${n:-0} inputs ran, expected $runs"; exit 1; }
echo "fuzz $kind: $n inputs without a crash, hang or sanitizer report"
