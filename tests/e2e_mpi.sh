#!/usr/bin/env bash
# bin/mp2sim-mpi on 1, 2 and 4 ranks gives bin/mp2sim's results byte for byte: exit status,
# messages (less the program's name), stats (less the "host" object), profile, image and
# end-state dump, on every committed trace and on freshly generated small frames of every
# variant (wz, wt, wzo/wto with static and dynamic balancing, precompositing); the timeline
# and the per-PE table too; and a rank count that cannot split the machine is one line and
# exit status 2.  Needs Open MPI's mpirun (tools/deps.txt); 4 ranks run oversubscribed.
set -u
. "$(dirname "$0")/lib_e2e.sh"

if ! command -v mpirun >/dev/null 2>&1 || [ ! -x "$BIN/mp2sim-mpi" ]; then
    echo "e2e_mpi: skipped: mpirun (Open MPI, tools/deps.txt) or $BIN/mp2sim-mpi is missing"
    exit 0
fi
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_btl_vader_single_copy_mechanism=none # no ptrace rights needed (containers)
# under make asan, the ranks do not check for leaks: Open MPI keeps allocations of plugins it
# unloads at MPI_Finalize, which LeakSanitizer cannot attribute (bin/mp2sim runs still check)
MPIRUN=(env "ASAN_OPTIONS=${ASAN_OPTIONS:+$ASAN_OPTIONS:}detect_leaks=0"
        mpirun -q --oversubscribe --bind-to none --mca mpi_yield_when_idle 1)

# run TAG TRACE RANKS ARGS...: the outputs of one run in $tmp/TAG.* (RANKS 0: bin/mp2sim)
run() {
    local tag=$1 tr=$2 k=$3
    shift 3
    local img=() cmd=("$BIN/mp2sim")
    grep -q '^\.output' "$tr" && img=(--image "$tmp/$tag.png")
    [ "$k" -gt 0 ] && cmd=("${MPIRUN[@]}" -np "$k" "$BIN/mp2sim-mpi")
    "${cmd[@]}" "$tr" --quiet --stats "$tmp/$tag.json" --profile "$tmp/$tag.prof" \
        --dump "$tmp/$tag.pmem" "${img[@]}" --threads 1 "$@" >"$tmp/$tag.out" 2>"$tmp/$tag.err"
    echo $? >"$tmp/$tag.rc"
    sed -i 's/^mp2sim-mpi: /mp2sim: /' "$tmp/$tag.err"
    if [ -f "$tmp/$tag.json" ]; then
        grep -v '"host"' "$tmp/$tag.json" >"$tmp/$tag.stats"
        rm -f "$tmp/$tag.json"
    fi
}

# same A B: every output of run A equals that of run B
same() {
    local a=$1 b=$2 x
    for x in rc out err stats prof png pmem tl tsv; do
        if [ -f "$tmp/$a.$x" ] || [ -f "$tmp/$b.$x" ]; then
            cmp -s "$tmp/$a.$x" "$tmp/$b.$x" || { echo "  $x differs" >&2; return 1; }
        fi
    done
}

compare() {
    local tr=$1 name k
    name=$(basename "$tr" .trace)
    rm -f "$tmp"/one.* "$tmp"/np*.*
    run one "$tr" 0
    for k in ${RANKS:-1 2 4}; do
        run "np$k" "$tr" "$k"
        check "$name: $k rank(s) = mp2sim" same one "np$k"
    done
}

for tr in traces/*.trace traces/frames/*.trace; do
    compare "$tr"
done
# the microbenchmarks (one kernel at many distances and sizes) on 4 ranks, the finest split
# (E2E_MPI_BENCH_RANKS="1 2 4" for all three; each mpirun costs about a second)
for tr in traces/bench/*.trace; do
    RANKS=${E2E_MPI_BENCH_RANKS:-4} compare "$tr"
done

# fresh frames: phantom head, 64^3, 1K PEs, every variant
gen() {
    local name=$1
    shift
    "$BIN/pwarp" --volume phantom:head --size 64 --pes 1024 --view 30,20,10 "$@" \
        -o "$tmp/fresh_$name" >/dev/null 2>"$tmp/gen.err"
    check "pwarp $name" test $? -eq 0
}
gen wz --alg wz
gen wt --alg wt
gen wt_pre --alg wt --precomposite
gen wzo_static --alg wzo --threshold 10 --lb static
gen wto_static --alg wto --threshold 10 --lb static
gen wzo_dynamic --alg wzo --threshold 10 --lb dynamic
gen wto_dynamic --alg wto --threshold 10 --lb dynamic
gen wto_dynamic_pre --alg wto --threshold 10 --lb dynamic --precomposite
for tr in "$tmp"/fresh_*.trace; do
    compare "$tr"
done

# the timeline and the per-PE table (one instruction at a time), and the plain interpreter
tl_compare() {
    local tr=$1 name k
    name=$(basename "$tr" .trace)
    rm -f "$tmp"/one.* "$tmp"/np*.*
    for k in 0 2 4; do
        local tag=np$k
        [ "$k" = 0 ] && tag=one
        run "$tag" "$tr" "$k" --timeline "$tmp/$tag.tl" --pe-stats "$tmp/$tag.tsv"
        [ "$k" -gt 0 ] && check "$name: timeline and per-PE table, $k ranks = mp2sim" same one "$tag"
    done
    rm -f "$tmp"/one.* "$tmp"/np*.*
    run one "$tr" 0 --engine plain
    run np2 "$tr" 2 --engine plain
    check "$name: plain interpreter, 2 ranks = mp2sim" same one np2
}
tl_compare traces/core_fault.trace
tl_compare "$tmp/fresh_wto_dynamic.trace"

# hand-made traces: every network at distances past a rank's rows, faults in held runs
cat >"$tmp/hand_net.trace" <<'T'
.mp2trace 1
.machine pes=1024
    iproc r0
    ixproc r1
    iyproc r2
    itof r3, r0
    fmuli r3, r3, 0x3dcccccd      ; 0.1
    xget r4, r0, n, 9
    xget r5, r0, se, 37
    xgetc r6, r0, w, 3
    xget r7, r0, s, 65535
    muli r8, r0, 97
    andi r8, r8, 1023
    rsend r9, r8, r0
    andi r10, r0, 7
    rsend r11, r10, r0             ; collisions: 8 destinations
    rfetch r12, r8, r3
    muli r13, r0, 4
    rstx32 r0, r8, r13, 100
    rldx32 r14, r8, r13, 100
    rstx32 r0, r10, r10, 200       ; overlapping unaligned words: byte collisions
    rldx8 r15, r10, r13, 101
    gti r16, r0, 300
    if r16
        raddf s1, r3
        radd s2, r0
        rmaxf s3, r3
        rminf s4, r3
        rmax s5, r2
        rmin s6, r1
        count s7, r1
        first s8, r0
        gor s9, r0
        scanadd r17, r0
    endif
    lis r18, s1
    raddf s10, r3
    halt
T
compare "$tmp/hand_net.trace"
cat >"$tmp/hand_fault.trace" <<'T'
.mp2trace 1
.machine pes=4096 pmem=256
    iproc r0
    muli r1, r0, 4
    gti r2, r0, 3000
    li r5, 0
    div r6, r0, r5
    if r2
        stx32 r0, r1, 0           ; beyond the declared 256 bytes: the layout grows
    endif
    muli r3, r0, 40
    ldx32 r4, r3, 0               ; PE 1639 on: outside 64 KB (on the second rank of 4)
    halt
T
compare "$tmp/hand_fault.trace"
cat >"$tmp/hand_route.trace" <<'T'
.mp2trace 1
.machine pes=1024
    iproc r0
    gti r1, r0, 700
    muli r2, r0, 2
    if r1
        rsend r3, r2, r0          ; PE 701 on: past the last PE
    endif
    halt
T
compare "$tmp/hand_route.trace"

# a rank count that does not split the machine: one line from rank 0, exit 2
"${MPIRUN[@]}" -np 3 "$BIN/mp2sim-mpi" traces/example.trace --quiet >"$tmp/bad.out" 2>"$tmp/bad.err"
check "3 ranks on 32 rows: exit 2" test $? -eq 2
check "3 ranks: one line" test "$(wc -l <"$tmp/bad.err")" -eq 1
check "3 ranks: the rule and the counts that fit" \
    grep -q '^mp2sim-mpi: 3 ranks cannot split machine mp2-1k (1024 PEs, 32 rows of 32): the rank count must divide the rows and give every rank a power-of-two share of PEs (here: 1, 2, 4, 8, 16, 32)$' "$tmp/bad.err"
"${MPIRUN[@]}" -np 2 "$BIN/mp2sim-mpi" traces/example.trace --machine "$tmp/none.cfg" \
    --quiet >"$tmp/bad.out" 2>"$tmp/bad.err"
check "a missing config on 2 ranks: exit 2" test $? -eq 2
check "a missing config on 2 ranks: one line" test "$(wc -l <"$tmp/bad.err")" -eq 1

finish e2e_mpi
