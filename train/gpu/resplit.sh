#!/usr/bin/env bash
# Re-split the parts that ../shared/gpu/stage.sh wrote (.gpu/part00.., 60 MiB each) into smaller ones,
# so that one part plus this repo's tracked files stays under the 64 MiB a device call may carry
# (the repo holds policies and figures: 4.5 MB at the end of 2026-12-15, and 60 MiB + that is over).
#   bash train/gpu/resplit.sh [MiB per part, default 48]
# The payload's checksum in .gpu/MANIFEST is of the whole payload and stays; only the part list changes.
set -euo pipefail
size=${1:-48}
[ -f .gpu/MANIFEST ] || { echo "resplit: no .gpu/MANIFEST (run ../shared/gpu/stage.sh first)" >&2; exit 2; }
tmp=$(mktemp -d)
cat $(grep '^part' .gpu/MANIFEST | sed 's|^|.gpu/|') > "$tmp/payload.tar"
echo "$(grep '^sha256=' .gpu/MANIFEST | cut -d= -f2)  $tmp/payload.tar" | sha256sum -c --quiet
rm -f .gpu/part*
split -b "${size}M" -d "$tmp/payload.tar" .gpu/part
grep -v '^part' .gpu/MANIFEST > "$tmp/MANIFEST"
(cd .gpu && ls part*) >> "$tmp/MANIFEST"
mv "$tmp/MANIFEST" .gpu/MANIFEST
rm -rf "$tmp"
echo "resplit: $(grep -c '^part' .gpu/MANIFEST) parts of at most ${size} MiB: $(grep '^part' .gpu/MANIFEST | tr '\n' ' ')"
