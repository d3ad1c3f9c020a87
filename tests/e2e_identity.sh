#!/usr/bin/env bash
# The blocked engine (1 and 2 host threads, and an odd range size) gives the plain
# interpreter's results byte for byte: exit status, messages, stats (less the "host" object),
# profile, image and end-state dump, on every committed trace and on freshly generated small
# frames of every variant (wz, wt, wzo/wto with none/static/dynamic balancing,
# precompositing), and on the corner cases of uniform registers (tests/data/uniform_*.trace).
set -u
. "$(dirname "$0")/lib_e2e.sh"

compare() {
    local tr=$1 name
    name=$(basename "$tr" .trace)
    rm -f "$tmp"/plain.* "$tmp"/b1.* "$tmp"/b2.* "$tmp"/b3.*
    sim_run plain "$tr" --engine plain
    sim_run b1 "$tr" --threads 1
    sim_run b2 "$tr" --threads 2
    sim_run b3 "$tr" --threads 3 --block 100
    check "$name: blocked, 1 thread = plain" same plain b1
    check "$name: blocked, 2 threads = plain" same plain b2
    check "$name: blocked, 3 threads, 128-PE ranges = plain" same plain b3
}

for tr in traces/*.trace traces/bench/*.trace traces/frames/*.trace tests/data/uniform_*.trace; do
    compare "$tr"
done

# registers holding one value on every PE (tests/data/uniform_*.trace): besides being equal
# to the plain interpreter, the fault inside a uniform-address load names the lowest active
# PE, and divisions by zero of uniform operands count once per active PE
sim_run b1 tests/data/uniform_fault.trace --threads 2
check "uniform fault: exit 3" test "$(cat "$tmp/b1.rc")" = 3
check "uniform fault: PE 10 at address 70000" grep -q \
    'uniform_fault.trace:15: fault at pc 7 (ldx32): PE 10: 4-byte access at address 70000 is outside PE memory (65536 bytes)' "$tmp/b1.err"
sim_run b1 tests/data/uniform_reduce.trace --threads 2
check "uniform divisions by zero: 2560" grep -q '"divide_by_zero": 2560,' "$tmp/b1.stats"

# fresh frames: phantom head, 64^3, 1K PEs
gen_fresh wz --alg wz
gen_fresh wt --alg wt
gen_fresh wt_pre --alg wt --precomposite
gen_fresh wzo_none --alg wzo --threshold 10 --lb none
gen_fresh wto_none --alg wto --threshold 10 --lb none
gen_fresh wto_static --alg wto --threshold 10 --lb static
gen_fresh wzo_dynamic --alg wzo --threshold 10 --lb dynamic
gen_fresh wto_dynamic --alg wto --threshold 10 --lb dynamic
for tr in "$tmp"/fresh_*.trace; do
    compare "$tr"
done

# held instructions that fault or outgrow the host layout: the earliest instruction wins,
# at its lowest PE, though later ranges of PEs fault earlier in the run
hand_fault "$tmp/hand_fault.trace"
cat >"$tmp/hand_grow.trace" <<'T'
.mp2trace 1
.machine pes=4096 pmem=256
    iproc r0
    andi r1, r0, 1023
    muli r1, r1, 60
    gti r2, r0, 2000
    if r2
        stx32 r0, r1, 0           ; beyond the declared 256 bytes from PE 2001 on
        ldx32 r3, r1, 0
        addi r3, r3, 1
    endif
    radd s1, r3
    halt
T
fault2="$tmp/hand_fault2.trace"
cat >"$fault2" <<'T'
.mp2trace 1
.machine pes=4096
    iproc r0
    muli r1, r0, 4
    lti r2, r0, 4000
    if r2
        addi r3, r0, 7
    endif
    muli r3, r0, 20
    ldx8 r4, r3, 0                ; PE 3277 on: outside 64 KB
    li r6, 70000
    muli r5, r0, 0
    ldx8 r4, r6, 0                ; every PE, PE 0 first: outside, but later
    halt
T
for tr in "$tmp"/hand_*.trace; do
    compare "$tr"
done
"$BIN/mp2sim" "$tmp/hand_fault.trace" --quiet --threads 2 2>"$tmp/e.err"
check "held fault: exit 3" test $? -eq 3
check "held fault: the earliest instruction at its lowest PE" \
    grep -q 'PE 1639: 4-byte access at address 65560' "$tmp/e.err"
"$BIN/mp2sim" "$fault2" --quiet --threads 2 2>"$tmp/e.err"
check "held fault before a later one at a lower PE" \
    grep -q 'fault at pc 7 (ldx8): PE 3277: 1-byte access at address 65540' "$tmp/e.err"

# the engine options parse strictly
"$BIN/mp2sim" traces/example.trace --quiet --threads 0 2>"$tmp/e.err"
check "--threads 0 is bad input" test $? -eq 2
check "--threads 0 says why" grep -q -- '--threads 0: expected a number of threads, 1..256' "$tmp/e.err"
for bad in 2x ' 2' +2 02 -1 '' 257; do
    "$BIN/mp2sim" traces/example.trace --quiet --threads "$bad" 2>/dev/null
    check "--threads '$bad' is bad input" test $? -eq 2
done
"$BIN/mp2sim" traces/example.trace --quiet --block 0x40 --threads 0x2 >/dev/null
check "--block/--threads take 0x hex" test $? -eq 0
"$BIN/mp2sim" traces/example.trace --quiet --block 1048577 2>"$tmp/e.err"
check "--block past 1048576 is bad input" test $? -eq 2
check "--block says why" grep -q -- '--block 1048577: expected a number of PEs, 1..1048576' "$tmp/e.err"
"$BIN/mp2sim" traces/example.trace --quiet --engine fast 2>"$tmp/e.err"
check "--engine fast is bad input" test $? -eq 2
finish e2e_identity
