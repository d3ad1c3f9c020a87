#!/usr/bin/env bash
# e2e_robust.sh — what a run leaves behind and how options are read, for mp2sim, pwarp,
# tinspect and tools/bench.sh: every numeric option parsed strictly (a table of bad values,
# each exit 2 with one line), output paths checked before the run (exit 2, nothing written),
# no file of a failed run left and no stale companion of an older run, temporary files
# removed on SIGINT/SIGTERM and a killed run's .tmp cleaned by the next run, stdout that
# cannot be written (exit 1), --tf with t0 < 0 rejected.  Run from the repository root; BIN = binaries.
set -u
. tests/lib_e2e.sh
SIM=$BIN/mp2sim
PW=$BIN/pwarp
TI=$BIN/tinspect

# status WANT NAME CMD...: exit status WANT and (for 2) exactly one line on stderr
status() {
    local want=$1 name=$2
    shift 2
    "$@" >"$tmp/out" 2>"$tmp/err"
    local got=$? lines
    lines=$(wc -l <"$tmp/err")
    if [ "$got" -ne "$want" ]; then
        echo "FAIL: $name: exit $got, want $want: $(head -3 "$tmp/err")"
        fail=$((fail + 1))
    elif [ "$want" -eq 2 ] && [ "$lines" -ne 1 ]; then
        echo "FAIL: $name: $lines lines on stderr, want 1: $(cat "$tmp/err")"
        fail=$((fail + 1))
    else
        pass=$((pass + 1))
    fi
}

# ---- strict numeric options: every one, every kind of bad value --------------------------
bad_ints=("" " 5" "5 " "+5" "5x" "x5" "1.5" "1e3" "010" "0x" "--5" "99999999999999999999999")
T=traces/core_loop.trace
for v in "${bad_ints[@]}" -1; do
    status 2 "mp2sim --max-cycles '$v'" "$SIM" "$T" --quiet --max-cycles "$v"
    status 2 "pwarp --size '$v'" "$PW" --native --size "$v"
    status 2 "pwarp --pes '$v'" "$PW" --native --pes "$v"
    status 2 "pwarp --take '$v'" "$PW" --native --take "$v"
    status 2 "pwarp --pmem '$v'" "$PW" --native --pmem "$v"
    status 2 "tinspect mkpmem --pes '$v'" "$TI" mkpmem "$tmp/m.pmem" --pes "$v" --bytes 8
    status 2 "tinspect mkpmem --bytes '$v'" "$TI" mkpmem "$tmp/m.pmem" --pes 4 --bytes "$v"
    status 2 "tinspect mkpmem random:'$v'" "$TI" mkpmem "$tmp/m.pmem" --pes 4 --bytes 8 --fill "random:$v"
    status 2 "tinspect imgdiff --tol '$v'" "$TI" imgdiff traces/frames/head64_wt_1k.native.png traces/frames/head64_wt_1k.native.png --tol "$v"
    status 2 "tinspect hot -n '$v'" "$TI" hot traces/core_loop.trace "$tmp/none.prof" -n "$v"
    status 2 "tinspect diff -n '$v'" "$TI" diff "$tmp/none.prof" "$tmp/none.prof" -n "$v"
done
for v in "${bad_ints[@]}" -2; do
    status 2 "pwarp --threshold '$v'" "$PW" --native --threshold "$v"
done
# out of range is an error, never clamped
status 2 "mp2sim --max-cycles 2^64" "$SIM" "$T" --quiet --max-cycles 18446744073709551616
status 2 "pwarp --threshold 256" "$PW" --native --threshold 256
status 2 "tinspect imgdiff --tol 256" "$TI" imgdiff a.png b.png --tol 256
status 2 "pwarp --pmem 1023" "$PW" --native --pmem 1023
# the accepted forms: decimal, 0x hex, and 0
status 0 "mp2sim --max-cycles 0" "$SIM" "$T" --quiet --max-cycles 0
status 0 "mp2sim --max-cycles 0x100000" "$SIM" "$T" --quiet --max-cycles 0x100000
status 3 "mp2sim --max-cycles 10 (a fault, not clamped)" "$SIM" "$T" --quiet --max-cycles 10
status 0 "mkpmem --pes 0x10" "$TI" mkpmem "$tmp/m.pmem" --pes 0x10 --bytes 8
bad_reals=("" "1,2" "1,2,3,4" " 1,2,3" "1 ,2,3" "1,2,3 " "1,,3" "0x1p3,0,0" "inf,0,0" "nan,0,0"
           "1e999,0,0" "1,2,3x" "a,b,c" "1.,.,3" "1e,2,3")
for v in "${bad_reals[@]}"; do
    status 2 "pwarp --view '$v'" "$PW" --native --view "$v"
    status 2 "pwarp --tf '$v'" "$PW" --native --tf "$v"
done
# --tf t0 < 0 is rejected (value 0 must stay transparent: both renderers rely on it)
status 2 "pwarp --tf -1,100,0.3" "$PW" --native --size 16 --pes 1024 --tf -1,100,0.3
check "--tf t0 < 0 message" grep -q "t0 must be >= 0" "$tmp/err"
status 0 "pwarp --tf 0,100,0.3" "$PW" --native --size 16 --pes 1024 --tf 0,100,0.3
status 0 "pwarp --view -30.5,1e1,.5" "$PW" --native --size 16 --pes 1024 --view -30.5,1e1,.5

# ---- output paths are checked before the run: exit 2, nothing else written ---------------
mkdir "$tmp/o"
for opt in --stats --profile --timeline --image --dump; do
    status 2 "mp2sim $opt into a missing folder" "$SIM" traces/core_image.trace --quiet \
        --stats "$tmp/o/s.json" "$opt" "$tmp/nodir/f"
    check "mp2sim $opt: no other output" test -z "$(ls "$tmp/o")"
done
status 2 "mp2sim --stats on a folder" "$SIM" "$T" --quiet --stats "$tmp/o"
status 2 "pwarp -o into a missing folder" "$PW" --size 16 --pes 1024 -o "$tmp/nodir/x"
check "pwarp: message names the path" grep -q "$tmp/nodir/x.native.png: cannot write" "$tmp/err"
status 2 "tinspect mkpmem into a missing folder" "$TI" mkpmem "$tmp/nodir/m.pmem" --pes 4 --bytes 8

# ---- a failed pwarp run leaves nothing, and never mixes with an older run ----------------
status 0 "pwarp: a run that fits" "$PW" --size 16 --pes 1024 --alg wz -o "$tmp/o/f"
check "pwarp: its four files" test "$(ls "$tmp/o" | tr '\n' ' ')" = "f.json f.native.png f.pmem f.trace "
cp "$tmp/o/f.trace" "$tmp/old.trace"
cp "$tmp/o/f.json" "$tmp/old.json"
# 256^3 wto on 4K PEs needs more than 64 KB per PE: generation fails after the render
status 2 "pwarp: PMEM overflow" "$PW" --size 64 --pes 1024 --alg wto --lb static --pmem 4096 -o "$tmp/o/f"
check "pwarp: overflow message" grep -q "bytes of PE memory per PE but the machine has" "$tmp/err"
check "pwarp: failed run left nothing" test "$(ls "$tmp/o" | tr '\n' ' ')" = "f.json f.native.png f.pmem f.trace "
check "pwarp: the older run's files untouched" cmp -s "$tmp/o/f.json" "$tmp/old.json"
check "pwarp: the older run's trace untouched" cmp -s "$tmp/o/f.trace" "$tmp/old.trace"
status 0 "pwarp --native over a full run" "$PW" --native --size 16 --pes 1024 --alg wz -o "$tmp/o/f"
check "pwarp --native: the stale trace and pmem are gone" test "$(ls "$tmp/o" | tr '\n' ' ')" = "f.json f.native.png "
status 0 "pwarp: static balancing" "$PW" --size 16 --pes 1024 --alg wzo --lb static -o "$tmp/o/g"
status 0 "pwarp: then without balancing" "$PW" --size 16 --pes 1024 --alg wzo -o "$tmp/o/g"
check "pwarp: no heatmap or balance trace of the older run" \
    test "$(ls "$tmp/o" | grep '^g' | tr '\n' ' ')" = "g.json g.native.png g.pmem g.trace "
# mp2sim: a fault writes none of the outputs
status 3 "mp2sim fault" "$SIM" traces/core_fault.trace --quiet --stats "$tmp/o/fault.json"
check "mp2sim fault: no stats" test ! -e "$tmp/o/fault.json"

# ---- stdout that cannot be written ------------------------------------------------------
if [ -w /dev/full ]; then
    status 1 "mp2sim > /dev/full" sh -c "$SIM $T > /dev/full"
    check "mp2sim > /dev/full: message" grep -q "standard output: write failed" "$tmp/err"
    status 1 "mp2sim --help > /dev/full" sh -c "$SIM --help > /dev/full"
    status 1 "pwarp > /dev/full" sh -c "$PW --native --size 16 --pes 1024 > /dev/full"
    status 1 "tinspect disasm > /dev/full" sh -c "$TI disasm $T > /dev/full"
    status 1 "mp2sim --stats, stdout full" sh -c "$SIM $T --stats $tmp/o/full.json > /dev/full"
    check "mp2sim: no outputs of a run whose stdout failed" test ! -e "$tmp/o/full.json"
fi

# ---- signals and killed runs ------------------------------------------------------------
# a killed run's temporary file (its process is gone) is removed by the next run of that output
sh -c 'exit 0' &
deadpid=$!
wait $deadpid
echo partial >"$tmp/o/k.json.tmp.$deadpid"
echo mine >"$tmp/o/k.json.tmp.$$" # a live process's temporary file stays
status 0 "mp2sim after a killed run" "$SIM" "$T" --quiet --stats "$tmp/o/k.json"
check "stale .tmp removed" test ! -e "$tmp/o/k.json.tmp.$deadpid"
check "a live process's .tmp kept" test -e "$tmp/o/k.json.tmp.$$"
rm -f "$tmp/o/k.json.tmp.$$"
# SIGTERM / SIGINT while the outputs are pending: the process dies of the signal, no .tmp left.
# A shell started with SIGINT ignored (a background job of a non-interactive shell, e.g.
# `nohup make test &`) cannot give it back to its children, and pwarp rightly keeps an
# ignored SIGINT ignored: the SIGINT case is then skipped, with a line saying so.
for sig in TERM INT; do
    if [ $sig = INT ] && [ "$(trap -p INT)" = "trap -- '' SIGINT" ]; then
        echo "e2e_robust: SIGINT is ignored in this shell (started as a background job): its case is skipped"
        continue
    fi
    mkdir -p "$tmp/s$sig"
    (trap - INT; exec "$PW" --size 128 --pes 1024 --alg wt -o "$tmp/s$sig/x" >/dev/null 2>&1) &
    pid=$!
    for _ in $(seq 1 600); do
        ls "$tmp/s$sig" | grep -q '\.tmp\.' && break
        kill -0 $pid 2>/dev/null || break
        sleep 0.05
    done
    kill -$sig $pid 2>/dev/null
    wait $pid
    rc=$?
    check "SIG$sig: died of the signal (status $rc)" test $rc -gt 128
    check "SIG$sig: no temporary file left" test -z "$(ls "$tmp/s$sig" | grep '\.tmp\.')"
    check "SIG$sig: no output of the interrupted run" test -z "$(ls "$tmp/s$sig")"
done

# ---- .machine pes= without --machine: the spec sizes only -------------------------------
printf '.mp2trace 1\n.machine pes=32768\n    halt\n' >"$tmp/p32k.trace"
status 2 ".machine pes=32768 without a config" "$SIM" "$tmp/p32k.trace"
check ".machine pes=32768 message" grep -q "p32k.trace:2: .machine pes=32768: no built-in machine of that size" "$tmp/err"
sed s/32768/65536/ "$tmp/p32k.trace" >"$tmp/p64k.trace"
status 0 ".machine pes=65536 with a config" "$SIM" --quiet --machine tests/data/mp2-64k.cfg "$tmp/p64k.trace"
printf '.mp2trace 1\n.machine pes=2048\n    halt\n' >"$tmp/p2k.trace"
status 0 ".machine pes=2048: the 64x32 spec machine" "$SIM" "$tmp/p2k.trace"
check ".machine pes=2048 grid" grep -q "mp2-2k (2048 PEs, 64x32" "$tmp/out"

# ---- a machine larger than the host's memory: one line, exit 2, before any allocation ----
sed -e 's/^name = test-64k/name = huge/' -e 's/^pes = 65536 .*/pes = 1048576/' \
    -e 's/^grid = 256x256/grid = 1024x1024/' tests/data/mp2-64k.cfg >"$tmp/huge.cfg"
printf '.mp2trace 1\n.machine pes=1048576 pmem=65536\n    halt\n' >"$tmp/huge.trace"
# the check counts what the trace declares it needs, not the machine's whole PMEM: a trace
# that declares nothing runs on the same machine
printf '.mp2trace 1\n.machine pes=1048576\n    halt\n' >"$tmp/small1m.trace"
status 0 "1M PEs, a trace that needs little PMEM" "$SIM" --quiet --machine sim/configs/mp2-1m.cfg "$tmp/small1m.trace"
host_kib=$(awk '/^MemTotal:/ {print $2}' /proc/meminfo 2>/dev/null)
if [ -n "$host_kib" ] && [ "$host_kib" -lt $((64 * 1024 * 1024)) ]; then
    status 2 "1M PEs x 64 KiB on a smaller host" "$SIM" --machine "$tmp/huge.cfg" "$tmp/huge.trace"
    check "host memory message" grep -qE '^mp2sim: machine huge: 1048576 PEs x 65536 bytes of PMEM need 64\.[0-9] GiB; this host has [0-9.]+ GiB of memory$' "$tmp/err"
    check "host memory: one line" test "$(wc -l <"$tmp/err")" -eq 1
else
    echo "e2e_robust: host has 64 GiB or more: the host-memory check is skipped"
fi

# bin/xcore-bench (make bench): a bad size is one usage line and exit 2; a run prints its line
for arg in abc 5x 0 010 +5 " 5" "" 2000000 99999999999999999999; do
    status 2 "xcore-bench $arg" "$BIN/xcore-bench" "$arg"
    check "xcore-bench $arg: usage" grep -q '^usage: xcore-bench \[KB' "$tmp/err"
done
status 0 "xcore-bench 4" "$BIN/xcore-bench" 4
check "xcore-bench 4: its line" grep -qE '^xcore: per 64-byte line of 4 KB, two threads: rewritten [0-9.]+ ns alone, [0-9.]+ ns after the other thread read it; read [0-9.]+ ns after the other wrote it$' "$tmp/out"

# tools/bench.sh (make bench): a bad count of runs or idle seconds is one line and exit 2,
# before anything runs
for v in x 0 1.5 -1 " 3" 03; do
    status 2 "bench.sh RUNS='$v'" env RUNS="$v" BIN="$BIN" bash tools/bench.sh
    check "bench.sh RUNS='$v': message" grep -q "^bench: RUNS=$v: must be a whole number of runs" "$tmp/err"
    check "bench.sh RUNS='$v': no table" test ! -s "$tmp/out"
done
for v in x 1.5 -1 03; do
    status 2 "bench.sh COLD_IDLE='$v'" env COLD_IDLE="$v" BIN="$BIN" bash tools/bench.sh
    check "bench.sh COLD_IDLE='$v': message" grep -q "^bench: COLD_IDLE=$v: must be a whole number of seconds" "$tmp/err"
done

finish e2e_robust
