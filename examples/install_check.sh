#!/usr/bin/env bash
# Install metafab from a clone that is then deleted, run it from an empty folder on a copy of
# the default recipe (no PDK beside it: the built-in one), and compare its masks with
# `cargo run --release -- run` in this checkout. Exit 0 when the bytes match.
#     bash examples/install_check.sh
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
git clone --quiet "$repo" "$tmp/clone"
# Working-tree changes not yet committed travel too, so the check is of this tree.
(cd "$repo" && git diff HEAD) | (cd "$tmp/clone" && git apply --allow-empty)
cargo install --quiet --path "$tmp/clone" --root "$tmp/root" --locked
rm -rf "$tmp/clone"
mkdir -p "$tmp/empty" "$tmp/recipes"
cp "$repo/layouts/fisheye140.toml" "$tmp/recipes/"
(cd "$tmp/empty" && "$tmp/root/bin/metafab" run "$tmp/recipes/fisheye140.toml" --out "$tmp/installed" --quiet --baseline none.json)
(cd "$repo" && cargo run --quiet --release -- run layouts/fisheye140.toml --out "$tmp/repo" --quiet)
ls -A "$tmp/empty" | grep -q . && { echo "the installed binary wrote into its working folder"; exit 1; }
grep -o '"found_by": "[^"]*"' "$tmp/installed/layout.json"
for f in metasurface.gds aperture.gds; do
  a=$(sha256sum < "$tmp/installed/$f"); b=$(sha256sum < "$tmp/repo/$f")
  echo "$f installed ${a%% *} repo ${b%% *}"
  [ "$a" = "$b" ] || { echo "$f differs"; exit 1; }
done
echo "install check: same masks"
