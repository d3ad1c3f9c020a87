#!/usr/bin/env bash
# Regenerates the ISA table in README.md (between the isa-table markers) from isa.def,
# through `tinspect isa --markdown`.  Usage: tools/isadoc.sh BIN_DIR
set -eu
bin=${1:-bin}
tmp=$(mktemp)
table=$(mktemp)
"$bin/tinspect" isa --markdown >"$table"
awk -v table="$table" '
    /<!-- isa-table-begin -->/ { print; while ((getline line < table) > 0) print line; skip = 1; next }
    /<!-- isa-table-end -->/ { skip = 0 }
    !skip { print }
' README.md >"$tmp"
mv "$tmp" README.md
rm -f "$table"
