#!/usr/bin/env bash
# bench.sh — how fast the simulator is, honestly measured.  Run by `make bench`; BIN = the
# binaries' folder (another build's folder compares builds: BIN=/tmp/old/bin).
#
# Traces: the MR brain frames (128³ and 256³; wz, wt, and wto with threshold 10 and static
# balancing; 16K PEs; view 30,20,0), generated once with $BIN/pwarp into FRAMES (default
# build/bench-frames next to BIN) and skipped with a message when data/ has no MR brain
# (`make data`); then the committed traces (traces/bench_*.trace, traces/bench/, traces/frames/).
#
# Per trace and host thread count (THREADS, default "1 2"; a build without --threads runs
# once), one line, from the run of median CPU seconds of RUNS runs back to back (default 3):
#   PE-instr    plural instructions x PEs
#   spec/cal ms simulated time on the spec machine and the calibrated one (sim/configs/*-cal.cfg)
#   paper ms    the real MP-2's measured time (the paper's Tables 3 and 5) where it has one
#   cpu/wall s  host CPU (user + system) and wall seconds of the whole mp2sim process (timed
#               on its own: peak RSS comes from one more run under /usr/bin/time)
#   PEi/cpu-s   PE-instructions per host CPU second; PEi/wall-s per wall second
#   x sim       slowdown: host CPU seconds / simulated seconds (spec)
#   x real      host CPU seconds / the real machine's seconds
#   RSS MB      peak resident memory; decl MB: declared PMEM (.machine pmem= or the image)
#               plus 64 registers per PE; ratio RSS / decl
#   cold s      (the MR brain frames, the first thread count) CPU seconds of the same run
#               again after the host has been idle COLD_IDLE seconds (default 3; 0: not
#               run, "-"), and cold x real: on a virtual machine that hands its free memory
#               back to the hypervisor (Linux free page reporting), the fresh memory a frame
#               fills costs more then; on other hosts the same as cpu s
# Before the table and after it, bin/xcore-bench's line: what a cache line shared by the two
# host threads costs, i.e. whether the host has put the cores where they share a cache.
# Public tools only: bash (its time), /usr/bin/time, date, awk, sort.
set -u
BIN=${BIN:-bin}
FRAMES=${FRAMES:-$(dirname "$BIN")/build/bench-frames}
THREADS=${THREADS:-1 2}
COLD_IDLE=${COLD_IDLE:-3}
TIMEFORMAT='%3U %3S %3R'
RUNS=${RUNS:-3}
case $RUNS in '' | *[!0-9]* | 0*) echo "bench: RUNS=$RUNS: must be a whole number of runs, 1 or more" >&2; exit 2 ;; esac
case $COLD_IDLE in '' | *[!0-9]* | 0?*) echo "bench: COLD_IDLE=$COLD_IDLE: must be a whole number of seconds (0: no cold run)" >&2; exit 2 ;; esac
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
shopt -s nullglob
if [ ! -x /usr/bin/time ]; then
    echo "bench: needs /usr/bin/time (Debian package time)" >&2
    exit 2
fi
"$BIN/mp2sim" --help 2>&1 | grep -q -- '--threads' || THREADS=-

# json KEY FILE: the first numeric value of "KEY": in FILE
json() { awk -v k="\"$1\":" '{ i = index($0, k); if (i) { s = substr($0, i + length(k));
    sub(/^ */, "", s); sub(/[,}].*/, "", s); print s; exit } }' "$2"; }

# paper NAME: the real MP-2's ms for the MR brain frames (Table 5: wz, wt; Table 3: wto T=10)
paper() {
    case $1 in
    mrbrain128_wz) echo 153 ;; mrbrain128_wt) echo 288 ;; mrbrain128_wto) echo 126 ;;
    mrbrain256_wz) echo 1182 ;; mrbrain256_wt) echo 2243 ;; mrbrain256_wto) echo 710 ;;
    *) echo - ;;
    esac
}

traces=()
if [ -f data/brain.256x256x109 ]; then
    mkdir -p "$FRAMES"
    for n in 128 256; do
        for a in wz wt wto; do
            p="$FRAMES/mrbrain${n}_$a"
            # kept from an earlier run unless this pwarp is newer (an image's form may change)
            [ -f "$p.trace" ] && [ -f "$p.pmem" ] && [ ! "$p.pmem" -ot "$BIN/pwarp" ] &&
                { traces+=("$p.trace"); continue; }
            extra=()
            [ $a = wto ] && extra=(--threshold 10 --lb static)
            echo "bench: generating $p (pwarp --volume mrbrain --size $n --alg $a ${extra[*]})" >&2
            if "$BIN/pwarp" --volume mrbrain --size $n --alg $a "${extra[@]}" --pes 16384 \
                --view 30,20,0 -o "$p" >/dev/null; then
                traces+=("$p.trace")
            else
                echo "bench: pwarp failed for $p" >&2
            fi
        done
    done
else
    echo "bench: no data/brain.256x256x109: the MR brain frames are skipped (make data)" >&2
fi
traces+=(traces/bench_*.trace traces/bench/*.trace traces/frames/*.trace)
status=0

# where the host has put the two cores (bin/xcore-bench's line), before the table and after
# it (it may move them meanwhile), a blank line between it and the table
placement() {
    [ -x "$BIN/xcore-bench" ] || return 0
    [ "$1" = after ] && echo
    "$BIN/xcore-bench" || status=1
    [ "$1" = before ] && echo
    return 0
}
placement before
printf '%-30s %3s %10s %9s %9s %7s %7s %7s %10s %10s %7s %7s %7s %7s %5s %7s %7s\n' trace thr \
    PE-instr "spec ms" "cal ms" "paper" "cpu s" "wall s" "PEi/cpu-s" "PEi/wall-s" "x sim" \
    "x real" "RSS MB" "decl MB" ratio "cold s" "cold xr"
for tr in "${traces[@]}"; do
    name=$(basename "$tr" .trace)
    pes=$(awk '/^\.machine/ { for (i = 2; i <= NF; i++) if ($i ~ /^pes=/) { sub(/pes=/, "", $i); print $i } exit }' "$tr")
    pmem=$(awk '/^\.(machine|pmem)/ { for (i = 2; i <= NF; i++) if ($i ~ /^(pmem|bytes)=/) {
        sub(/^[a-z]*=/, "", $i); if ($i + 0 > m) m = $i + 0 } } END { print m + 0 }' "$tr")
    [ -n "$pes" ] || pes=16384
    case $pes in 16384) tag=16k ;; 4096) tag=4k ;; 1024) tag=1k ;; *) tag=none ;; esac
    cal=-
    if [ -f "sim/configs/mp2-$tag-cal.cfg" ]; then
        if "$BIN/mp2sim" --machine "sim/configs/mp2-$tag-cal.cfg" "$tr" --quiet \
            --stats "$T/cal.json" 2>/dev/null; then
            cal=$(json ms "$T/cal.json")
        fi
    fi
    first=1
    for thr in $THREADS; do
        args=()
        [ "$thr" != - ] && args=(--threads "$thr")
        : >"$T/times"
        ok=1
        for ((r = 0; r < RUNS; r++)); do
            # CPU and wall seconds of mp2sim alone, from bash's time (to the millisecond)
            if ! { time "$BIN/mp2sim" "$tr" --quiet --stats "$T/s.json" "${args[@]}" \
                2>"$T/err"; } 2>"$T/time"; then
                echo "bench: $tr failed: $(head -1 "$T/err")" >&2
                ok=0
                break
            fi
            cat "$T/time" >>"$T/times"
        done
        # peak RSS from one more run under /usr/bin/time, not timed: bash's time of it would
        # count /usr/bin/time's own start too (3-4 ms of CPU here, 5 % of a 128³ wto frame),
        # and /usr/bin/time's own times are to the centisecond
        if [ $ok = 1 ] && ! /usr/bin/time -f '%M' -o "$T/rss" "$BIN/mp2sim" "$tr" --quiet \
            --stats "$T/r.json" "${args[@]}" 2>"$T/err"; then
            echo "bench: $tr failed: $(head -1 "$T/err")" >&2
            ok=0
        fi
        if [ $ok = 0 ]; then
            status=1
            continue
        fi
        rss=$(tail -1 "$T/rss")
        # the run of median CPU seconds (the lower middle one of an even count)
        read -r u s w < <(awk '{ print $1 + $2, $0 }' "$T/times" | sort -n -k1,1 |
            awk -v n="$RUNS" 'NR == int((n + 1) / 2) { print $2, $3, $4 }')
        cold=-
        if [ $first = 1 ] && [ "$(paper "$name")" != - ] && [ "$COLD_IDLE" != 0 ]; then
            sleep "$COLD_IDLE"
            if { time "$BIN/mp2sim" "$tr" --quiet "${args[@]}" 2>/dev/null; } 2>"$T/ctime"; then
                cold=$(awk '{ print $1 + $2 }' "$T/ctime")
            fi
        fi
        first=0
        awk -v name="$name" -v thr="$thr" -v pei="$(json pe_instructions "$T/s.json")" \
            -v spec="$(json ms "$T/s.json")" -v cal="$cal" -v paper="$(paper "$name")" \
            -v u="$u" -v s="$s" -v w="$w" -v rss="$rss" -v pes="$pes" -v pmem="$pmem" \
            -v cold="$cold" 'BEGIN {
            cpu = u + s
            decl = pes * (pmem + 64 * 4) / 1048576
            rmb = rss / 1024
            pr = paper == "-" ? "-" : sprintf("%.0f", paper)
            xr = paper == "-" ? "-" : sprintf("%.3g", cpu / (paper / 1000))
            cm = cal == "-" ? "-" : sprintf("%.2f", cal)
            cs = cold == "-" ? "-" : sprintf("%.3f", cold)
            cx = cold == "-" || paper == "-" ? "-" : sprintf("%.3g", cold / (paper / 1000))
            printf "%-30s %3s %10.4g %9.2f %9s %7s %7.3f %7.3f %10.3g %10.3g %7.3g %7s %7.0f %7.0f %5.2f %7s %7s\n",
                name, thr, pei, spec, cm, pr, cpu, w, (cpu > 0 ? pei / cpu : 0),
                (w > 0 ? pei / w : 0), (spec > 0 ? cpu / (spec / 1000) : 0), xr, rmb, decl,
                (decl > 0 ? rmb / decl : 0), cs, cx
        }'
    done
done
placement after
for extra in tools/bench-*.sh; do
    echo
    BIN="$BIN" bash "$extra" || status=1
done
exit $status
