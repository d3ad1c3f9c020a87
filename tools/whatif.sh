#!/usr/bin/env bash
# tools/whatif.sh — the paper's closing claim, tested: frames per second of the MR brain at
# 256³ and 512³, Wt and WtO (threshold 10, static balancing), on the 16K MP-2, on 64K- and
# 1M-PE machines at MP-2 speeds, and on the current-technology machine (sim/configs/
# tech-1m.cfg).  The MP-2 machines use the calibrated parameters of tools/calibrate.sh
# (acu.issue and router.setup, fitted to the paper's Table 5 16K row only:
# sim/configs/mp2-16k-cal.cfg, mp2-64k-cal.cfg, mp2-1m-cal.cfg).  A frame is what the paper
# times: every region but the PPS (as tools/calibrate.sh).
#
# Each frame is generated once with pwarp (view 30,20,0, as make bench) into WORKDIR and
# simulated with bin/mp2sim, one at a time.  A run is skipped, with the reason, where
#   - the frame does not fit the 64 KB of PE memory (pwarp says so),
#   - the simulator would need more memory than this host has available now or than
#     WHATIF_MAX_GIB (default 12: the host is shared) -- the trace's declared PE memory, its
#     registers and per-PE state, times the PE count -- (the line says how much, and how
#     many ranks of bin/mp2sim-mpi at 8 GiB each would hold it), or
#   - WtO with static balancing above WHATIF_WTO_MAX_PES PEs (default 65536): the host's
#     static balancing plan moves nodes one hop per iteration along a snake of all PEs, so
#     its time grows with the square of the PE count (7 CPU s at 64K for 64³; about 30 CPU
#     minutes at 1M).
# Prints one tab-separated line per run and, at the end, the table in Markdown.
#   tools/whatif.sh [WORKDIR]   (default out/whatif; BIN=bin; SIZES="256 512";
#                                MACHINES="16k 64k 1m tech")
set -u
cd "$(dirname "$0")/.."
W=${1:-out/whatif}
BIN=${BIN:-bin}
SIZES=${SIZES:-256 512}
MACHINES=${MACHINES:-16k 64k 1m tech}
WTO_MAX=${WHATIF_WTO_MAX_PES:-65536}
MAX_GIB=${WHATIF_MAX_GIB:-12}
VIEW=30,20,0
mkdir -p "$W"
if [ ! -f "${MP2_DATA:-data}/brain.256x256x109" ]; then
    echo "whatif: no ${MP2_DATA:-data}/brain.256x256x109 (make data)" >&2
    exit 2
fi

pes_of() { case $1 in 16k) echo 16384 ;; 64k) echo 65536 ;; 1m | tech) echo 1048576 ;; esac; }
cfg_of() {
    case $1 in 16k) echo sim/configs/mp2-16k-cal.cfg ;; 64k) echo sim/configs/mp2-64k-cal.cfg ;;
    1m) echo sim/configs/mp2-1m-cal.cfg ;; tech) echo sim/configs/tech-1m.cfg ;; esac
}
mhz_of() { awk -F'[=#]' '/^clock_mhz/ { gsub(/ /, "", $2); print $2 }' "$1"; }

# cycles of the frame: the run less the PPS region (tools/calibrate.sh)
frame_cycles() {
    awk '{ if (match($0, /"cycles": [0-9]+/) && !tot) tot = substr($0, RSTART + 10, RLENGTH - 10) + 0
           if (match($0, /\{"name": "pps", "entries": [0-9]+, "cycles": [0-9]+/)) {
               s = substr($0, RSTART, RLENGTH); sub(/.*"cycles": /, "", s); pps = s + 0 } }
         END { print tot - pps }' "$1"
}

# host bytes mp2sim needs for a trace on P PEs: what the trace declares per PE (laid out as
# sim_init does), registers and per-PE state
need_bytes() {
    local decl
    decl=$(sed -n 's/^\.machine .*pmem=\([0-9]*\).*/\1/p' "$1" | head -1)
    awk -v d="${decl:-0}" -v p="$2" 'BEGIN { c = int((d + 255) / 256) * 256; if (c < 256) c = 256
        s = int((c + 63) / 64) * 64 + 64; printf "%.0f\n", p * (s + 4 * 64 * 2 + 16) }'
}
avail_bytes() { awk '/^MemAvailable:/ { printf "%.0f\n", $2 * 1024 }' /proc/meminfo; }
gib() { awk -v b="$1" 'BEGIN { printf "%.1f", b / 2^30 }'; }

declare -A cell
printf 'size\talg\tmachine\tPEs\tresult\tframe_ms\tframes_per_s\tsim_wall_s\tsim_peak_GiB\n'
for n in $SIZES; do
    for alg in wt wto; do
        for mach in $MACHINES; do
            pes=$(pes_of "$mach") cfg=$(cfg_of "$mach")
            key="$n/$alg/$mach"
            p="$W/mrbrain${n}_${alg}_${pes}"
            extra=()
            [ "$alg" = wto ] && extra=(--threshold 10 --lb static)
            if [ "$alg" = wto ] && [ "$pes" -gt "$WTO_MAX" ]; then
                cell[$key]="not run (static plan O(P²) on the host)"
                printf '%s\t%s\t%s\t%s\t%s\n' "$n" "$alg" "$mach" "$pes" "${cell[$key]}"
                continue
            fi
            if [ ! -f "$p.trace" ] && [ ! -f "$p.nofit" ]; then
                if ! "$BIN/pwarp" --volume mrbrain --size "$n" --alg "$alg" "${extra[@]}" \
                    --pes "$pes" --view "$VIEW" -o "$p" >"$p.pwarp.out" 2>"$p.pwarp.err"; then
                    cp "$p.pwarp.err" "$p.nofit"
                fi
            fi
            if [ -f "$p.nofit" ]; then
                cell[$key]="does not fit ($(grep -o 'needs [0-9]* bytes of PE memory per PE' "$p.nofit" | head -1 || true))"
                printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$n" "$alg" "$mach" "$pes" "does not fit" "$(head -1 "$p.nofit")"
                continue
            fi
            need=$(need_bytes "$p.trace" "$pes") avail=$(avail_bytes)
            cap=$(awk -v g="$MAX_GIB" 'BEGIN { printf "%.0f", g * 2^30 }')
            [ "$cap" -lt "$avail" ] && avail=$cap
            if [ ! -f "$p.$mach.json" ] && [ "$need" -gt "$avail" ]; then
                ranks=$(awk -v b="$need" 'BEGIN { r = b / (8 * 2^30); print (r == int(r)) ? r : int(r) + 1 }')
                cell[$key]="not run (needs $(gib "$need") GiB; $ranks ranks of 8 GiB)"
                printf '%s\t%s\t%s\t%s\t%s\n' "$n" "$alg" "$mach" "$pes" "${cell[$key]}"
                continue
            fi
            j="$p.$mach.json"
            if [ ! -f "$j" ]; then
                /usr/bin/time -f '%e %M' -o "$p.$mach.time" "$BIN/mp2sim" --machine "$cfg" \
                    "$p.trace" --quiet --stats "$j.tmp" >/dev/null 2>"$p.$mach.err" &&
                    mv "$j.tmp" "$j"
            fi
            if [ ! -f "$j" ]; then
                cell[$key]="failed ($(head -1 "$p.$mach.err"))"
                printf '%s\t%s\t%s\t%s\t%s\n' "$n" "$alg" "$mach" "$pes" "${cell[$key]}"
                continue
            fi
            cyc=$(frame_cycles "$j") mhz=$(mhz_of "$cfg")
            read -r wall kb <"$p.$mach.time" 2>/dev/null || { wall=?; kb=0; }
            ms=$(awk -v c="$cyc" -v f="$mhz" 'BEGIN { printf "%.4g", c / f / 1000 }')
            fps=$(awk -v c="$cyc" -v f="$mhz" 'BEGIN { v = f * 1e6 / c
                if (v >= 1000) printf "%.0f", v; else printf "%.4g", v }')
            cell[$key]="$fps ($ms ms)"
            printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$n" "$alg" "$mach" "$pes" run "$ms" \
                "$fps" "$wall" "$(gib $((kb * 1024)))"
        done
    done
done

echo
printf '| frame |'
for mach in $MACHINES; do
    case $mach in 16k) printf ' MP-2 16K |' ;; 64k) printf ' 64K at MP-2 speeds |' ;;
    1m) printf ' 1M at MP-2 speeds |' ;; tech) printf ' 1M current technology |' ;; esac
done
echo
printf '|---|'
for mach in $MACHINES; do printf -- '---|'; done
echo
for n in $SIZES; do
    for alg in wt wto; do
        name="$n³ Wt"
        [ "$alg" = wto ] && name="$n³ WtO T=10 static"
        printf '| %s |' "$name"
        for mach in $MACHINES; do printf ' %s |' "${cell[$n/$alg/$mach]:-}"; done
        echo
    done
done
