#!/usr/bin/env bash
# e2e_mp2sim.sh — bin/mp2sim end to end: exit statuses (0 halt, 2 bad input, 3 fault) with
# their one-line messages, the default machine, outputs written whole (no temporary files
# left, nothing written on a fault), and determinism: two runs of traces/core_image.trace
# give byte-identical stats (but the "host" line), profile, timeline, PNG and dump.
# Then tinspect annotate/hot on the profile.  Run from the repository root; BIN = binaries.
set -u
BIN=${BIN:-bin}
SIM=$BIN/mp2sim
CFG=tests/data/core-1k.cfg
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fails=0
ok() { echo "ok   $1"; }
bad() { echo "FAIL $1"; fails=$((fails + 1)); }

# expect STATUS NAME CMD...: run, compare the exit status
expect() {
    local want=$1 name=$2
    shift 2
    "$@" >"$T/out" 2>"$T/err"
    local got=$?
    if [ "$got" -eq "$want" ]; then ok "$name (exit $got)"; else bad "$name: exit $got, want $want: $(cat "$T/err")"; fi
}
# stderr_is TEXT NAME
stderr_is() {
    if [ "$(cat "$T/err")" = "$1" ]; then ok "$2 message"; else bad "$2 message: got '$(cat "$T/err")', want '$1'"; fi
}

expect 0 "--help" "$SIM" --help
grep -q "exit status: 0 halted, 1 internal error, 2 bad input, 3 simulated fault" "$T/out" \
    && ok "--help lists exit statuses" || bad "--help lists exit statuses"
expect 2 "no trace" "$SIM"
expect 2 "unknown option" "$SIM" --frobnicate traces/core_loop.trace
stderr_is "mp2sim: unknown option '--frobnicate' (try --help)" "unknown option"
expect 2 "missing argument" "$SIM" traces/core_loop.trace --stats
expect 2 "missing trace file" "$SIM" "$T/none.trace"
printf 'name = x\nbogus = 3\n' >"$T/bad.cfg"
expect 2 "bad config" "$SIM" --machine "$T/bad.cfg" traces/core_loop.trace
stderr_is "mp2sim: $T/bad.cfg:2: unknown key 'bogus'" "bad config"
expect 2 "trace for another PE count" "$SIM" --machine sim/configs/mp2-16k.cfg traces/core_loop.trace
stderr_is "mp2sim: traces/core_loop.trace:5: trace is written for 1024 PEs; machine mp2-16k has 16384" \
    "PE count"
expect 2 "--image without .output" "$SIM" --machine "$CFG" traces/core_loop.trace --image "$T/x.png"
printf '.mp2trace 1\n    li r60, 1\n    halt\n' >"$T/regs.trace"
expect 2 "register the machine lacks" "$SIM" --machine sim/configs/mp1-16k.cfg "$T/regs.trace"
stderr_is "mp2sim: $T/regs.trace:2: li uses r60; machine mp1-16k has 48 PE registers" "registers"

# the default machine: the spec MP-2 with the trace's .machine pes
expect 0 "default machine" "$SIM" traces/core_loop.trace
grep -q "on mp2-1k (1024 PEs, 32x32, 12.5 MHz)" "$T/out" && ok "default machine is mp2-1k" \
    || bad "default machine is mp2-1k: $(head -1 "$T/out")"

# a simulated fault: exit 3, one line naming PE, pc, line and address; no outputs
expect 3 "PMEM fault" "$SIM" --machine "$CFG" traces/core_fault.trace --stats "$T/f.json" --profile "$T/f.prof"
stderr_is "mp2sim: traces/core_fault.trace:12: fault at pc 4 (ldx32): PE 661: 4-byte access at address 66100 is outside PE memory (65536 bytes)" \
    "PMEM fault"
[ ! -e "$T/f.json" ] && [ ! -e "$T/f.prof" ] && ok "fault writes no outputs" || bad "fault writes no outputs"
printf '.mp2trace 1\n    sli s0, 1\n' >"$T/end.trace"
expect 3 "running off the end" "$SIM" --machine "$CFG" "$T/end.trace"

# determinism and complete outputs
for i in 1 2; do
    expect 0 "core_image run $i" "$SIM" --machine "$CFG" traces/core_image.trace --quiet \
        --stats "$T/s$i.json" --profile "$T/p$i.prof" --timeline "$T/t$i.json" \
        --image "$T/i$i.png" --dump "$T/d$i.pmem"
done
[ ! -s "$T/out" ] && ok "--quiet prints nothing" || bad "--quiet prints nothing"
for f in p.prof t.json i.png d.pmem; do
    a="$T/${f%%.*}1.${f#*.}"
    b="$T/${f%%.*}2.${f#*.}"
    [ -s "$a" ] && cmp -s "$a" "$b" && ok "identical $f" || bad "identical $f"
done
grep -v '"host"' "$T/s1.json" >"$T/s1.det"
grep -v '"host"' "$T/s2.json" >"$T/s2.det"
cmp -s "$T/s1.det" "$T/s2.det" && ok "identical stats (but host)" || bad "identical stats (but host)"
grep -q '"host": {"seconds": ' "$T/s1.json" && ok "stats has a host line" || bad "stats has a host line"
[ "$(head -c 8 "$T/i1.png" | od -An -c | tr -d ' ')" = "211PNG\r\n032\n" ] && ok "PNG signature" \
    || bad "PNG signature"
[ "$(head -c 7 "$T/d1.pmem")" = "MP2PMEM" ] && ok "dump is a .pmem image" || bad "dump is a .pmem image"
ls "$T" | grep -q '\.tmp\.' && bad "temporary files left" || ok "no temporary files left"

# the inspector's profile verbs, once tinspect dispatches them
if "$BIN/tinspect" --help 2>&1 | grep -q annotate; then
    expect 0 "tinspect annotate" "$BIN/tinspect" annotate traces/core_image.trace "$T/p1.prof"
    grep -q "st8 r10, s0, 8" "$T/out" && ok "annotate lists instructions" || bad "annotate lists instructions"
    expect 0 "tinspect hot" "$BIN/tinspect" hot traces/core_image.trace "$T/p1.prof" -n 3
    grep -q "by masked PE-cycles" "$T/out" && ok "hot has both rankings" || bad "hot has both rankings"
    expect 2 "annotate with another trace's profile" "$BIN/tinspect" annotate traces/core_loop.trace "$T/p1.prof"
else
    echo "skip tinspect annotate/hot: tinspect does not dispatch them yet"
fi

# an endless loop stops at --max-cycles with a fault, not a hang
printf '.mp2trace 1\ntop:\n    jmp top\n' >"$T/loop.trace"
expect 3 "endless loop stops at --max-cycles" "$BIN/mp2sim" "$T/loop.trace" --max-cycles 5000
grep -q "loop.trace:3: fault at pc 0 (jmp): the run went past 5000 cycles" "$T/err" &&
    ok "--max-cycles message" || bad "--max-cycles message"
expect 2 "--max-cycles needs a number" "$BIN/mp2sim" "$T/loop.trace" --max-cycles many

echo "e2e_mp2sim: $fails failure(s)"
[ "$fails" -eq 0 ]
