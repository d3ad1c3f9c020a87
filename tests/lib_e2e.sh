# lib_e2e.sh — sourced by the end-to-end scripts tests/e2e_*.sh: BIN, a scratch folder $tmp
# removed on exit, and check NAME CMD... which counts CMD's success in $pass / $fail and names
# a failure; finish NAME prints "NAME: P passed, F failed" and returns the status.
# For the scripts that compare runs of the simulator (e2e_identity.sh, e2e_mpi.sh): sim_run,
# same and gen_fresh below.
BIN=${BIN:-bin}
pass=0
fail=0
check() {
    local name=$1
    shift
    if "$@"; then pass=$((pass + 1)); else fail=$((fail + 1)); echo "FAIL: $name"; fi
}
finish() {
    echo "$1: $pass passed, $fail failed"
    [ "$fail" -eq 0 ]
}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# sim_run TAG TRACE ARGS...: the simulator ("${SIM[@]}", bin/mp2sim unless the caller sets the
# array SIM) on TRACE with ARGS; the outputs of the run in $tmp/TAG.*: .rc (exit status), .out,
# .err (with "mp2sim-mpi: " read as "mp2sim: "), .stats (the stats JSON less its "host" line),
# .prof, .pmem (the end-state dump) and .png when the trace names an .output
sim_run() {
    local tag=$1 tr=$2
    shift 2
    local img=() cmd=("$BIN/mp2sim")
    [ -n "${SIM+set}" ] && cmd=("${SIM[@]}")
    grep -q '^\.output' "$tr" && img=(--image "$tmp/$tag.png")
    "${cmd[@]}" "$tr" --quiet --stats "$tmp/$tag.json" --profile "$tmp/$tag.prof" \
        --dump "$tmp/$tag.pmem" "${img[@]}" "$@" >"$tmp/$tag.out" 2>"$tmp/$tag.err"
    echo $? >"$tmp/$tag.rc"
    sed -i 's/^mp2sim-mpi: /mp2sim: /' "$tmp/$tag.err"
    if [ -f "$tmp/$tag.json" ]; then
        grep -v '"host"' "$tmp/$tag.json" >"$tmp/$tag.stats"
        rm -f "$tmp/$tag.json"
    fi
}

# same A B: every output of run A equals that of run B (what sim_run keeps, and a timeline
# .tl and per-PE table .tsv where the runs wrote them); names the first that differs
same() {
    local a=$1 b=$2 x
    for x in rc out err stats prof png pmem tl tsv; do
        if [ -f "$tmp/$a.$x" ] || [ -f "$tmp/$b.$x" ]; then
            cmp -s "$tmp/$a.$x" "$tmp/$b.$x" || { echo "  $x differs" >&2; return 1; }
        fi
    done
}

# gen_fresh NAME ARGS...: a fresh frame from bin/pwarp, $tmp/fresh_NAME.* (phantom head, 64³,
# 1K PEs, view 30,20,10, and ARGS: the variant), checked to succeed
gen_fresh() {
    local name=$1
    shift
    "$BIN/pwarp" --volume phantom:head --size 64 --pes 1024 --view 30,20,10 "$@" \
        -o "$tmp/fresh_$name" >/dev/null 2>"$tmp/gen.err"
    check "pwarp $name" test $? -eq 0
}

# hand_fault FILE: a trace whose held instructions fault or outgrow the host layout (4K PEs):
# divisions by zero, stores past the declared 256 bytes from PE 3001 on, a load outside 64 KB
# from PE 1639 on, and a later load that would fault only from PE 4096 on (never)
hand_fault() {
    cat >"$1" <<'T'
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
    muli r3, r0, 16
    ldx32 r4, r3, 0               ; later, and from PE 4096 on: never faults
    halt
T
}
