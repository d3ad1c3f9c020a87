#!/usr/bin/env bash
# e2e_deps.sh — tools/deps.sh, the dependency check of `make run` / `make test`, with packages
# made to look missing: a package list (DEPS_FILE) naming a stand-in pkg-config module
# (PKG_CONFIG_LIBDIR holds only the stand-in .pc files) and a stand-in command (on PATH or not),
# a stub `id` for root / not root, and a stub `apt-get` that records its arguments and, like
# the real one, makes the packages it installs present.  Nothing is installed on this machine.
set -u
. "$(dirname "$0")/lib_e2e.sh"

stub=$tmp/bin
pc=$tmp/pc
mkdir -p "$stub" "$pc"
pcfile() { printf 'Name: %s\nDescription: stand-in\nVersion: 1\n' "$1" >"$pc/$1.pc"; }
pcfile mp2fake-have
printf '#!/bin/sh\nexit 0\n' >"$stub/mp2fake-have-cmd"
# apt-get stub: one line of arguments per call; `install` makes the stand-ins of the packages
# it names present (package fakelib-dev -> module mp2fake-lib, fake-tool -> command mp2fake-tool)
cat >"$stub/apt-get" <<EOF
#!/bin/sh
echo "\$*" >>"$tmp/apt.log"
[ -n "\${APT_STUB_NOOP:-}" ] && exit 0
for a in "\$@"; do
    case "\$a" in
        fakelib-dev) printf 'Name: x\nDescription: x\nVersion: 1\n' >"$pc/mp2fake-lib.pc" ;;
        fake-tool) printf '#!/bin/sh\nexit 0\n' >"$stub/mp2fake-tool"; chmod +x "$stub/mp2fake-tool" ;;
        fake-opt) printf '#!/bin/sh\nexit 0\n' >"$stub/mp2fake-opt"; chmod +x "$stub/mp2fake-opt" ;;
    esac
done
EOF
chmod +x "$stub"/*
idstub() { printf '#!/bin/sh\n[ "$1" = -u ] && echo %s\n' "$1" >"$stub/id"; chmod +x "$stub/id"; }
reset() { rm -f "$tmp/apt.log" "$pc/mp2fake-lib.pc" "$stub/mp2fake-tool" "$stub/mp2fake-opt"; }

list=$tmp/deps.txt
cat >"$list" <<'EOF'
# stand-in list: two needs present, two missing, one missing test need, one missing optional
build  havelib-dev   pc:mp2fake-have
build  fakelib-dev   pc:mp2fake-lib
run    have-tool     cmd:mp2fake-have-cmd,cmd:sh   # two checks, both present
run    fake-tool     cmd:mp2fake-tool
test   fake-opt      cmd:mp2fake-opt               optional
EOF
# deps NEED...: tools/deps.sh with the stand-ins, stdout+stderr in $tmp/out, status in $rc
deps() {
    rc=0
    env -u DEPS_AS_ROOT PATH="$stub:$PATH" PKG_CONFIG_LIBDIR="$pc" PKG_CONFIG_PATH= \
        DEPS_FILE="${DEPS_LIST:-$list}" bash tools/deps.sh "$@" >"$tmp/out" 2>&1 || rc=$?
}
exact() { printf '%s\n' "$2" | cmp -s - "$1"; }
cmd="apt-get install -y --no-install-recommends fakelib-dev fake-tool"

# (a) not root: one line naming the exact command, exit 2, no apt-get call
reset; idstub 1000; deps run
check "not root: exit 2" test "$rc" -eq 2
check "not root: one line naming the command" \
    exact "$tmp/out" "deps.sh: missing Debian packages; as root run: apt-get update && $cmd"
check "not root: apt-get not called" test ! -e "$tmp/apt.log"
# DEPS_AS_ROOT=0 overrides a root id
reset; idstub 0; rc=0
PATH="$stub:$PATH" PKG_CONFIG_LIBDIR="$pc" DEPS_FILE="$list" DEPS_AS_ROOT=0 \
    bash tools/deps.sh run >"$tmp/out" 2>&1 || rc=$?
check "DEPS_AS_ROOT=0: exit 2, no apt-get" test "$rc" -eq 2 -a ! -e "$tmp/apt.log"

# (b) root: apt-get update once, then install of exactly the missing packages, then present
reset; idstub 0; deps run
check "root: exit 0 after installing" test "$rc" -eq 0
printf '%s\n' "-o DPkg::Lock::Timeout=600 update" \
    "-o DPkg::Lock::Timeout=600 install -y --no-install-recommends fakelib-dev fake-tool" >"$tmp/want"
check "root: update once, then install of exactly the missing ones" cmp -s "$tmp/want" "$tmp/apt.log"
check "root: says what it installed" grep -qx 'deps.sh: installed fakelib-dev fake-tool' "$tmp/out"
# ... and a second run finds everything present: no output, no apt-get call
rm -f "$tmp/apt.log"; deps run
check "root, second run: exit 0" test "$rc" -eq 0
check "root, second run: silent" test ! -s "$tmp/out"
check "root, second run: apt-get not called" test ! -e "$tmp/apt.log"
# an install that leaves a package missing fails with exit 2
reset; idstub 0; APT_STUB_NOOP=1 deps run
check "root, install without effect: exit 2" test "$rc" -eq 2
check "root, install without effect: names them" \
    grep -q '^deps.sh: still missing after installing: fakelib-dev fake-tool ' "$tmp/out"

# (c) everything present: silent, exit 0, no apt-get call, as root or not
for who in 0 1000; do
    reset; idstub $who; pcfile mp2fake-lib
    printf '#!/bin/sh\n' >"$stub/mp2fake-tool"; chmod +x "$stub/mp2fake-tool"
    deps run
    check "all present (id $who): exit 0, silent" test "$rc" -eq 0 -a ! -s "$tmp/out"
    check "all present (id $who): apt-get not called" test ! -e "$tmp/apt.log"
done

# the need selects the lines: build ignores the run line, test adds the optional one
reset; idstub 1000; pcfile mp2fake-lib; deps build
check "build: the run need is not checked" test "$rc" -eq 0 -a ! -s "$tmp/out"
# optional: named in one line, not installed, no failure; --optional installs it
reset; idstub 0; pcfile mp2fake-lib
printf '#!/bin/sh\n' >"$stub/mp2fake-tool"; chmod +x "$stub/mp2fake-tool"
deps test
check "optional missing: exit 0" test "$rc" -eq 0
check "optional missing: one line naming it" \
    exact "$tmp/out" "deps.sh: optional, not installed: fake-opt (what needs them skips; tools/deps.sh --optional test installs them)"
check "optional missing: apt-get not called" test ! -e "$tmp/apt.log"
deps --optional test
check "--optional: installs it" grep -qx -- '-o DPkg::Lock::Timeout=600 install -y --no-install-recommends fake-opt' "$tmp/apt.log"
check "--optional: exit 0" test "$rc" -eq 0

# bad use and a bad list: exit 2 with the line
deps
check "no need: exit 2 with usage" test "$rc" -eq 2 -a -s "$tmp/out"
printf 'build  libx-dev  pc:x\nbiuld  liby-dev  pc:y\n' >"$tmp/bad.txt"
DEPS_LIST=$tmp/bad.txt deps run
check "bad list: exit 2" test "$rc" -eq 2
check "bad list: file:line" grep -q "^deps.sh: $tmp/bad.txt:2: expected NEED PACKAGE" "$tmp/out"
printf 'build  libx-dev  dpkg:x\n' >"$tmp/bad.txt"
DEPS_LIST=$tmp/bad.txt deps run
check "unknown check: exit 2 with the line" grep -q "^deps.sh: $tmp/bad.txt:1: unknown check" "$tmp/out"

# the real list, no pkg-config module visible, not root: the library packages are named
reset; idstub 1000; DEPS_LIST=tools/deps.txt deps test
check "real list: exit 2" test "$rc" -eq 2
check "real list: names the pkg-config packages" grep -qx "deps.sh: missing Debian packages; as root run: apt-get update && apt-get install -y --no-install-recommends libpng-dev zlib1g-dev libzstd-dev liblz4-dev libisal-dev libcmocka-dev" "$tmp/out"

# make itself runs the check before building anything: exit 2 with the line, nothing built
reset; rc=0
PATH="$stub:$PATH" PKG_CONFIG_LIBDIR="$pc" DEPS_FILE="$list" DEPS_AS_ROOT=0 \
    make --no-print-directory BUILD="$tmp/build" BIN="$tmp/bin" test >"$tmp/out" 2>&1 || rc=$?
check "make test: exit 2" test "$rc" -eq 2
check "make test: the command line" grep -qx "deps.sh: missing Debian packages; as root run: apt-get update && $cmd" "$tmp/out"
check "make test: nothing built" test ! -e "$tmp/build"

finish e2e_deps
