# lib_e2e.sh — sourced by the end-to-end scripts tests/e2e_*.sh: BIN, a scratch folder $tmp
# removed on exit, and check NAME CMD... which counts CMD's success in $pass / $fail and names
# a failure; finish NAME prints "NAME: P passed, F failed" and returns the status.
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
