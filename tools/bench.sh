#!/usr/bin/env bash
# bench.sh — simulator speed on the committed benchmark traces (traces/bench_*.trace): per
# trace, the machine, simulated time, host time and simulated PE-instructions per host
# second; then every tools/bench-*.sh (other units' benchmark tables), with BIN passed on.  Public tools only (bash, date, grep, sed,
# the binaries).  Run by `make bench`; BIN = the binaries' folder.  MACHINE=CFG overrides the
# default machine (the spec MP-2 matching each trace's .machine pes).
set -u
BIN=${BIN:-bin}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
shopt -s nullglob
traces=(traces/bench_*.trace)
if [ ${#traces[@]} -eq 0 ]; then
    echo "bench: no traces/bench_*.trace" >&2
    exit 2
fi
# json KEY FILE: the first numeric value of "KEY": in FILE
json() { grep -o "\"$1\": [0-9.e+-]*" "$2" | head -1 | sed 's/.*: //'; }

printf '%-34s %-9s %12s %12s %10s %14s %10s\n' trace machine cycles "sim ms" "host s" \
    "PE-instr/s" slowdown
status=0
for tr in "${traces[@]}"; do
    args=()
    [ -n "${MACHINE:-}" ] && args=(--machine "$MACHINE")
    t0=$(date +%s%N)
    if ! "$BIN/mp2sim" "${args[@]}" "$tr" --quiet --stats "$T/s.json"; then
        echo "bench: $tr failed" >&2
        status=1
        continue
    fi
    t1=$(date +%s%N)
    wall_ms=$(( (t1 - t0) / 1000000 ))
    machine=$(grep -o '"name": "[^"]*"' "$T/s.json" | head -1 | sed 's/.*: "//; s/"//')
    host=$(json seconds "$T/s.json")
    printf '%-34s %-9s %12s %12.3f %10.3f %14.4g %10.4g\n' "$tr" "$machine" \
        "$(json cycles "$T/s.json")" "$(json ms "$T/s.json")" "$host" \
        "$(json pe_instructions_per_second "$T/s.json")" "$(json slowdown "$T/s.json")"
    printf '%-34s %s plural instructions, %s PE-instructions, process wall %d ms\n' "" \
        "$(json plural_instructions "$T/s.json")" "$(json pe_instructions "$T/s.json")" \
        "$wall_ms"
done
for extra in tools/bench-*.sh; do
    echo
    BIN="$BIN" bash "$extra" || status=1
done
exit $status
