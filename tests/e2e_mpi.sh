#!/usr/bin/env bash
# bin/mp2sim-mpi on 1, 2 and 4 ranks gives bin/mp2sim's results byte for byte: exit status,
# messages (less the program's name), stats (less the "host" object), profile, image and
# end-state dump, on the committed traces, on freshly generated small frames and on hand-made
# traces; the timeline and the per-PE table too; and a rank count that cannot split the machine
# is one line and exit status 2.  Needs Open MPI's mpirun (tools/deps.txt); 4 ranks run
# oversubscribed.  Every mpirun costs a second or more on a 2-core host (4 ranks of a frame's
# long loops of collectives, many more), so each case runs where it tells something:
#   2 and 4 ranks (every rank boundary inside the machine's rows: the X-net, router and
#     reduction traffic between ranks, faults on a rank past the first):
#       every committed trace (traces/*.trace, traces/frames/), but the 4K balance pass
#         (head64_wto_t10_static_4k.balance: 336 rounds of collectives) on 2 ranks only; the
#         balance pass runs on 4 ranks in the fresh 1K wzo static frame
#       fresh frames (phantom head 64³, 1K PEs, another view than the committed ones): wzo
#         static (and its balance pass), wzo dynamic, wto dynamic precomposited; wz, wt, wt
#         precomposited, wto static and wto dynamic are committed frames
#       the hand-made traces: every network instruction at distances past a rank's rows,
#         collisions, every reduction; memory faults and divisions by zero in held runs, the
#         faulting PE on the second rank of 4; a router send past the last PE
#   1 rank: example, core_fault, head64_wz_1k (a frame: .pmem input, image) and the hand-made
#     traces (every network instruction and fault kind)
#   4 ranks: the microbenchmarks at 1K (X-net distances 1..64 against a rank's 8 rows, router,
#     reductions) and at 16K the router, the reductions and X-net distances 32 and 64 (a
#     rank's 32 rows, and two ranks)
#   the timeline and the per-PE table (instructions one at a time), on 2 and 4 ranks:
#     core_fault, and the fresh wzo static frame (this frame only so: the others run the
#     blocked way); the plain interpreter on 2 ranks: the same two
# E2E_MPI_FULL=1 runs all of the above on 1, 2 and 4 ranks, with every microbenchmark, the fresh
# wz, wt, wt precomposited, wto static and wto dynamic frames, and the wzo static frame the
# blocked way too.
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

full=${E2E_MPI_FULL:-}

# run TAG TRACE RANKS ARGS...: the outputs of one run in $tmp/TAG.* (RANKS 0: bin/mp2sim)
run() {
    local tag=$1 tr=$2 k=$3
    shift 3
    local SIM=("$BIN/mp2sim")
    [ "$k" -gt 0 ] && SIM=("${MPIRUN[@]}" -np "$k" "$BIN/mp2sim-mpi")
    sim_run "$tag" "$tr" --threads 1 "$@"
}

# compare TRACE RANKS [tl]: bin/mp2sim's outputs and those of mp2sim-mpi on each rank count
# of RANKS ("1 2 4" under E2E_MPI_FULL); with tl, the timeline and the per-PE table too (and
# the instructions one at a time, as those outputs make them run)
compare() {
    local tr=$1 ranks=$2 tl=${3:-} name k tag
    name=$(basename "$tr" .trace)
    [ -n "$full" ] && ranks="1 2 4"
    rm -f "$tmp"/one.* "$tmp"/np*.*
    for k in 0 $ranks; do
        tag=np$k
        [ "$k" = 0 ] && tag=one
        local more=()
        [ -n "$tl" ] && more=(--timeline "$tmp/$tag.tl" --pe-stats "$tmp/$tag.tsv")
        run "$tag" "$tr" "$k" "${more[@]}"
        [ "$k" = 0 ] ||
            check "$name: $k rank(s) = mp2sim${tl:+, timeline and per-PE table too}" same one "$tag"
    done
}

# plain TRACE: the plain interpreter on 2 ranks = on bin/mp2sim
plain() {
    local name
    name=$(basename "$1" .trace)
    rm -f "$tmp"/one.* "$tmp"/np*.*
    run one "$1" 0 --engine plain
    run np2 "$1" 2 --engine plain
    check "$name: plain interpreter, 2 ranks = mp2sim" same one np2
}

for tr in traces/*.trace traces/frames/*.trace; do
    case $(basename "$tr" .trace) in
    example | core_fault | head64_wz_1k) compare "$tr" "1 2 4" ;;
    head64_wto_t10_static_4k.balance) compare "$tr" 2 ;;
    *) compare "$tr" "2 4" ;;
    esac
done
compare traces/core_fault.trace "2 4" tl
plain traces/core_fault.trace

bench=(traces/bench/*_1k*.trace traces/bench/reduce_16k.trace traces/bench/router_16k.trace
       traces/bench/xnet_16k_d32.trace traces/bench/xnet_16k_d64.trace)
[ -n "$full" ] && bench=(traces/bench/*.trace)
for tr in "${bench[@]}"; do
    compare "$tr" 4
done

gen_fresh wzo_static --alg wzo --threshold 10 --lb static
gen_fresh wzo_dynamic --alg wzo --threshold 10 --lb dynamic
gen_fresh wto_dynamic_pre --alg wto --threshold 10 --lb dynamic --precomposite
if [ -n "$full" ]; then
    gen_fresh wz --alg wz
    gen_fresh wt --alg wt
    gen_fresh wt_pre --alg wt --precomposite
    gen_fresh wto_static --alg wto --threshold 10 --lb static
    gen_fresh wto_dynamic --alg wto --threshold 10 --lb dynamic
fi
for tr in "$tmp"/fresh_*.trace; do
    case $tr in
    */fresh_wzo_static.trace)
        [ -n "$full" ] && compare "$tr" "2 4"
        compare "$tr" "2 4" tl ;;
    *) compare "$tr" "2 4" ;;
    esac
done
plain "$tmp/fresh_wzo_static.trace"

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
compare "$tmp/hand_net.trace" "1 2 4"
hand_fault "$tmp/hand_fault.trace"
compare "$tmp/hand_fault.trace" "1 2 4"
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
compare "$tmp/hand_route.trace" "1 2 4"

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
