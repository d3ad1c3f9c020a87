#!/usr/bin/env bash
# The committed frame traces: regenerating them gives byte-identical files (.pmem images: the
# same memory, whatever the form), and the simulator
# renders each to pwarp's native image within one grey level with no router collisions.
set -u
. "$(dirname "$0")/lib_e2e.sh"

BIN=$BIN bash tools/gen-frames.sh "$tmp/frames" 2>"$tmp/gen.log"
check "gen-frames runs" test $? -eq 0
# the committed images are the version 1 single stream, pwarp now writes chunked images:
# those are compared by what they hold (tinspect pmem's content line), the rest byte for byte
same_content() {
    local a b
    a=$("$BIN/tinspect" pmem "$1" 2>&1 | grep '^content:') && b=$("$BIN/tinspect" pmem "$2" 2>&1 |
        grep '^content:') && [ "$a" = "$b" ]
}
for f in traces/frames/*; do
    case $f in
    *.pmem) check "regenerated $(basename "$f") holds the same memory" \
        same_content "$f" "$tmp/frames/$(basename "$f")" ;;
    *) check "regenerated $(basename "$f") is byte-identical" cmp -s "$f" "$tmp/frames/$(basename "$f")" ;;
    esac
done
for f in "$tmp"/frames/*; do
    check "$(basename "$f") is committed" test -f "traces/frames/$(basename "$f")"
done
for tr in traces/frames/*.trace; do
    name=$(basename "$tr" .trace)
    "$BIN/mp2sim" "$tr" --quiet --stats "$tmp/$name.json" --image "$tmp/$name.png"
    check "$name simulates" test $? -eq 0
    check "$name equals the native image within 1" \
        "$BIN/tinspect" imgdiff "$tmp/$name.png" "traces/frames/$name.native.png" >/dev/null
    check "$name has no router collisions" grep -q '"router_collisions": 0[,}]' "$tmp/$name.json"
done
finish e2e_frames
