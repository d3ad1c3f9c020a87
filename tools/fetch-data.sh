#!/usr/bin/env bash
# fetch-data.sh DEST — fetch the volumes pwarp knows by name into DEST (default data/):
#   brain.256x256x109  the UNC MR brain, 8-bit  (Debian package tachyon-doc)
#   engine.256x256x110 the CT engine block, 8-bit (tachyon-doc)
#   brainsmall.den     the small MR brain, VolPack .den, 128x128x84 (libvolpack1-dev)
# The packages are downloaded with `apt-get download` and unpacked with `dpkg-deb -x` into a
# temporary folder; nothing is installed system-wide.
set -euo pipefail
dest="${1:-data}"
mkdir -p "$dest"
dest="$(cd "$dest" && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

download() {
    # Try once; on failure refresh the package lists once and try again.
    if ! (cd "$tmp" && apt-get download "$1" >/dev/null 2>&1); then
        if [ -z "${updated:-}" ]; then
            echo "fetch-data: apt-get download $1 failed; running apt-get update" >&2
            apt-get update >/dev/null 2>&1 || true
            updated=1
        fi
        (cd "$tmp" && apt-get download "$1") || {
            echo "fetch-data: cannot download Debian package $1" >&2; exit 1; }
    fi
}

# copy_one SRC DEST: copy a file, gunzipping it if SRC.gz is what the package ships.
copy_one() {
    local src="$1" out="$2"
    if [ -f "$src" ]; then
        cp "$src" "$out.tmp.$$"
    elif [ -f "$src.gz" ]; then
        gunzip -c "$src.gz" > "$out.tmp.$$"
    else
        echo "fetch-data: $src not found in the package" >&2; exit 1
    fi
    mv "$out.tmp.$$" "$out"
    echo "fetch-data: $out ($(stat -c %s "$out") bytes)"
}

download tachyon-doc
download libvolpack1-dev
for deb in "$tmp"/*.deb; do dpkg-deb -x "$deb" "$tmp/root"; done

vol="$tmp/root/usr/share/doc/tachyon/examples/scenes/vol"
copy_one "$vol/brain.256x256x109" "$dest/brain.256x256x109"
copy_one "$vol/engine.256x256x110" "$dest/engine.256x256x110"
den="$(find "$tmp/root" -name 'brainsmall.den*' | head -1)"
[ -n "$den" ] || { echo "fetch-data: brainsmall.den not found in libvolpack1-dev" >&2; exit 1; }
copy_one "${den%.gz}" "$dest/brainsmall.den"

# The files are fixed-size 8-bit volumes; a short download is an error here, not later.
check_size() {
    local f="$1" want="$2" got
    got="$(stat -c %s "$f")"
    [ "$got" -eq "$want" ] || { echo "fetch-data: $f: $got bytes, expected $want" >&2; exit 1; }
}
check_size "$dest/brain.256x256x109" $((256 * 256 * 109))
check_size "$dest/engine.256x256x110" $((256 * 256 * 110))
check_size "$dest/brainsmall.den" $((62 + 128 * 128 * 84))
