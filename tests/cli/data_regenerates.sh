# The embedded virtual subject regenerates byte for byte from its seeded
# command (data/make.sh), and its manifest names every file.
source "$(dirname "$0")/lib.bash"
expect_ok bash "$SRCDIR/data/make.sh" "$FES" "$SCRATCH/vs"
for f in "$SRCDIR"/data/virtual-subject/*.csv; do
  cmp -s "$f" "$SCRATCH/vs/$(basename "$f")" || fail "$(basename "$f") differs from its regeneration"
  grep -q "\"$(basename "$f")\"" "$SRCDIR/data/virtual-subject/manifest.json" || fail "$(basename "$f") not in manifest.json"
done
[[ $(ls "$SCRATCH/vs"/*.csv | wc -l) -eq 5 ]] || fail "expected 5 recordings"
finish
