#!/usr/bin/env bash
# End-to-end checks of bin/tinspect on the committed example trace, and --help on every binary.
set -u
. "$(dirname "$0")/lib_e2e.sh"

"$BIN/tinspect" disasm traces/example.trace >"$tmp/dis" 2>&1
check "disasm exit 0" test $? -eq 0
check "disasm lists every instruction" test "$(grep -cE '^ +[0-9]+ +[0-9]+  ' "$tmp/dis")" -eq 70
check "disasm shows labels" grep -qx 'loop:' "$tmp/dis"
check "disasm shows unit, class and source" \
    grep -qE '^ +7 +20  PE +LDD32 +ld32 r4, s0, 0 +; direct load' "$tmp/dis"

"$BIN/tinspect" summary traces/example.trace >"$tmp/sum" 2>&1
check "summary exit 0" test $? -eq 0
check "summary counts" grep -q '^instructions 70 static (55 plural, 15 singular), 2 labels' "$tmp/sum"
check "summary pmem" grep -q '^  bytes per PE 64' "$tmp/sum"
check "summary meta" grep -q '^  title            every instruction class' "$tmp/sum"

"$BIN/tinspect" summary --json traces/example.trace >"$tmp/json" 2>&1
check "summary --json exit 0" test $? -eq 0
check "json by_unit" grep -q '"by_unit": {"ACU": 15, "PE": 41, "XNET": 2, "ROUTER": 2, "REDUCE": 10}' "$tmp/json"
check "json pmem" grep -q '"pes": 1024, "bytes_per_pe": 64' "$tmp/json"

"$BIN/tinspect" summary "$tmp/nonexistent.trace" 2>"$tmp/err"
check "missing file exits 2" test $? -eq 2
check "missing file message" grep -q "^tinspect: $tmp/nonexistent.trace: cannot open" "$tmp/err"
"$BIN/tinspect" frobnicate 2>"$tmp/err"
check "unknown verb exits 2" test $? -eq 2

for b in mp2sim pwarp tinspect; do
    "$BIN/$b" --help >"$tmp/help" 2>&1
    check "$b --help exits 0" test $? -eq 0
    check "$b --help prints usage" grep -qi 'usage' "$tmp/help"
done

# With a profile: communication per unit and class, and per line in annotate.
"$BIN/mp2sim" --quiet traces/bench/router_1k.trace --profile "$tmp/r.prof"
check "profile written" test -s "$tmp/r.prof"
"$BIN/tinspect" summary traces/bench/router_1k.trace --profile "$tmp/r.prof" >"$tmp/sp" 2>&1
check "summary --profile exit 0" test $? -eq 0
check "summary --profile: router rounds per unit" \
    grep -qE '^  ROUTER +28 +[0-9]+ +0 +[0-9]+ +[0-9]+ +[0-9]+$' "$tmp/sp"
check "summary --profile: the all-to-one send tops communication" \
    grep -qE '^  pc +[0-9]+ line +[0-9]+ +[0-9]+ comm cycles +4096 rounds' "$tmp/sp"
"$BIN/tinspect" annotate traces/bench/router_1k.trace "$tmp/r.prof" >"$tmp/an"
check "annotate shows conflicts" grep -q 'rounds conflicts  instruction' "$tmp/an"
"$BIN/tinspect" summary traces/example.trace --profile "$tmp/r.prof" 2>"$tmp/err"
check "summary with another trace's profile exits 2" test $? -eq 2

# Determinism: the same input gives the same bytes.
"$BIN/tinspect" summary --json traces/example.trace >"$tmp/json2"
check "summary deterministic" cmp -s "$tmp/json" "$tmp/json2"

# pmem: the same content in both forms gives the same content line; the form line differs
"$BIN/tinspect" mkpmem "$tmp/c.pmem" --pes 100 --bytes 50 --fill random:3 --chunk-pes 8 >/dev/null
"$BIN/tinspect" mkpmem "$tmp/s.pmem" --pes 100 --bytes 50 --fill random:3 --single --zlib >/dev/null
"$BIN/tinspect" pmem "$tmp/c.pmem" >"$tmp/pc"
check "pmem exit 0" test $? -eq 0
"$BIN/tinspect" pmem "$tmp/s.pmem" >"$tmp/ps"
check "pmem: same content, either form" test "$(grep '^content:' "$tmp/pc")" = "$(grep '^content:' "$tmp/ps")"
check "pmem: chunked form" grep -qx 'form: version 2, 13 chunks of 8 PEs, stored' "$tmp/pc"
check "pmem: single form" grep -qx 'form: version 1, one stream, zlib' "$tmp/ps"
"$BIN/tinspect" mkpmem "$tmp/l.pmem" --pes 100 --bytes 50 --fill random:3 --chunk-pes 8 --lz4 >/dev/null
"$BIN/tinspect" pmem "$tmp/l.pmem" >"$tmp/pl"
check "pmem: same content, LZ4" test "$(grep '^content:' "$tmp/pc")" = "$(grep '^content:' "$tmp/pl")"
check "pmem: LZ4 form" grep -qx 'form: version 2, 13 chunks of 8 PEs, lz4' "$tmp/pl"
"$BIN/tinspect" mkpmem "$tmp/k.pmem" --pes 100 --bytes 50 --fill random:3 --chunk-pes 8 --cols >/dev/null
"$BIN/tinspect" pmem "$tmp/k.pmem" >"$tmp/pk"
check "pmem: same content, columns" test "$(grep '^content:' "$tmp/pc")" = "$(grep '^content:' "$tmp/pk")"
check "pmem: columns form" grep -qx 'form: version 2, 13 chunks of 8 PEs, lz4 columns' "$tmp/pk"
# noise: every column stored as it is (LZ4 would save nothing), 100 PEs x 50 bytes of it
check "pmem: columns by kind, noise" grep -qx 'units of the chunks: 0 stored once (0 bytes), 0 columns in LZ4 (0 bytes), 26 columns as they are (5000 bytes)' "$tmp/pk"
"$BIN/tinspect" mkpmem "$tmp/kz.pmem" --pes 100 --bytes 50 --fill zero --chunk-pes 8 --cols >/dev/null
"$BIN/tinspect" pmem "$tmp/kz.pmem" >"$tmp/pkz"
check "pmem: columns by kind, zeros" grep -qx 'units of the chunks: 26 stored once (650 bytes), 0 columns in LZ4 (0 bytes), 0 columns as they are (0 bytes)' "$tmp/pkz"
check "pmem: no columns line for other forms" test "$(grep -c '^units of the chunks' "$tmp/pl")" = 0
"$BIN/tinspect" mkpmem "$tmp/x.pmem" --pes 4 --bytes 4 --cols --single 2>"$tmp/err"
check "mkpmem --cols --single is bad input" test $? -eq 2
check "mkpmem --cols --single says why" grep -q -- '--cols is of the chunked form only' "$tmp/err"
"$BIN/tinspect" mkpmem "$tmp/x.pmem" --pes 4 --bytes 4 --lz4 --single 2>"$tmp/err"
check "mkpmem --lz4 --single is bad input" test $? -eq 2
check "mkpmem --lz4 --single says why" grep -q -- '--lz4 is of the chunked form only' "$tmp/err"
"$BIN/tinspect" pmem "$tmp/nonesuch.pmem" 2>"$tmp/err"
check "pmem of a missing file exits 2" test $? -eq 2

finish e2e_tinspect
