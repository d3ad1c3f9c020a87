#!/usr/bin/env bash
# The interconnect microbenchmarks (traces/bench/, from tools/gen-bench-traces.sh) on every
# machine config: simulated time per operation and the implied aggregate bandwidth, next to
# the published figures (X-net 23 GB/s on a 16K MP-1, 5.75 GB/s on a 4K MP-2; router 1.3 GB/s
# on a 16K MP-2, 325 MB/s on a 4K MP-2).  Public tools only: bash, awk and the binaries.
set -eu
BIN=${BIN:-bin}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# region NAME's cycles from a stats file
region_cycles() {
    awk -v n="\"$2\"" 'index($0, "{\"name\": " n ",") { sub(/.*"cycles": /, ""); sub(/,.*/, ""); print; exit }' "$1"
}
clock_mhz() { awk -F': ' '/"clock_mhz"/ { sub(/,/, "", $2); print $2; exit }' "$1"; }

printf '%-9s %-22s %12s %10s %12s %12s %7s\n' machine operation cycles/op "us/op" "GB/s" published ratio
for cfg in mp2-1k mp2-4k mp2-16k mp1-16k; do
    case $cfg in mp2-1k) tag=1k pes=1024 ;; mp2-4k) tag=4k pes=4096 ;; *) tag=16k pes=16384 ;; esac
    stats=$tmp/$cfg
    for t in xnet_${tag}_d1 xnet_${tag}_d8 xnet_${tag}_d64 router_$tag reduce_$tag; do
        "$BIN/mp2sim" --quiet --machine "sim/configs/$cfg.cfg" "traces/bench/$t.trace" \
            --stats "$stats.$t.json"
    done
    mhz=$(clock_mhz "$stats.router_$tag.json")
    row() { # label, stats file, region, words moved per op, published GB/s or -
        local c
        c=$(region_cycles "$2" "$3")
        awk -v m="$cfg" -v l="$1" -v c="$c" -v mhz="$mhz" -v w="$4" -v pub="$5" 'BEGIN {
            per = c / 4; us = per / mhz; gbs = w * 4 / (us * 1e-6) / 1e9
            if (pub == "-") printf "%-9s %-22s %12.0f %10.2f %12.3f %12s %7s\n", m, l, per, us, gbs, "-", "-"
            else printf "%-9s %-22s %12.0f %10.2f %12.3f %12.3f %7.2f\n", m, l, per, us, gbs, pub, gbs / pub }'
    }
    xpub=-
    rpub=-
    [ "$cfg" = mp1-16k ] && xpub=23
    [ "$cfg" = mp2-4k ] && xpub=5.75 && rpub=0.325
    [ "$cfg" = mp2-16k ] && rpub=1.3
    [ "$cfg" = mp1-16k ] && rpub=1.3
    row "xnet pipe d=1" "$stats.xnet_${tag}_d1.json" xnet_e_d1 $pes $xpub
    row "xnet pipe d=8" "$stats.xnet_${tag}_d8.json" xnet_e_d8 $pes -
    row "xnet pipe d=64" "$stats.xnet_${tag}_d64.json" xnet_e_d64 $pes -
    row "xnet copy d=8" "$stats.xnet_${tag}_d8.json" xnetc_e_d8 $pes -
    row "router identity" "$stats.router_$tag.json" rtr_identity $pes -
    row "router random perm" "$stats.router_$tag.json" rtr_random $pes $rpub
    row "router transpose" "$stats.router_$tag.json" rtr_transpose $pes -
    row "router bit-reversal" "$stats.router_$tag.json" rtr_bitrev $pes -
    row "router 2-to-1" "$stats.router_$tag.json" rtr_two_to_one $pes -
    row "router all-to-one" "$stats.router_$tag.json" rtr_all_to_one $pes -
    row "reduce radd" "$stats.reduce_$tag.json" red_radd 1 -
    row "scanadd" "$stats.reduce_$tag.json" red_scanadd $pes -
done
