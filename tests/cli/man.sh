#!/usr/bin/env bash
# The manual page documents every command and every option that --help shows:
# docs/fes.1 is what scripts/man.sh writes from the --help texts (regenerate
# with `scripts/man.sh build/fes > docs/fes.1` after changing a help text),
# and, checked on its own, every long option of every --help is in the page.
source "$SRCDIR/tests/cli/lib.bash"

page=$SRCDIR/docs/fes.1
bash "$SRCDIR/scripts/man.sh" "$FES_BIN" >"$SCRATCH/fes.1" || fail "scripts/man.sh failed"
if ! cmp -s "$SCRATCH/fes.1" "$page"; then
  fail "docs/fes.1 differs from the --help texts; run: scripts/man.sh build/fes > docs/fes.1"
  diff "$page" "$SCRATCH/fes.1" | head -20 >&2
fi

# Every command of 'fes --help', and every long option its --help names, in
# the page (as troff writes it: each - as \-).
mapfile -t cmds < <("$FES_BIN" --help | sed -n '/^commands:/,/^$/{s/^  \([a-z][a-z]*\) .*/\1/p}' | grep -vx help)
[[ ${#cmds[@]} -ge 9 ]] || fail "fes --help lists ${#cmds[@]} commands, expected at least 9"
for c in "${cmds[@]}"; do
  grep -q "^\.SS fes $c\$" "$page" || fail "fes.1 has no section for fes $c"
  for opt in $("$FES_BIN" "$c" --help | grep -o -- '--[a-z][a-z0-9-]*' | sort -u); do
    grep -qF -- "${opt//-/\\-}" "$page" || fail "fes.1 does not name $opt of fes $c"
  done
done

# man itself reads the page without a warning, where man is installed.
if command -v man >/dev/null 2>&1; then
  warn=$(MANWIDTH=80 man --warnings -l "$page" 2>&1 >/dev/null | head -5)
  [[ -z $warn ]] || fail "man warns on fes.1: $warn"
fi

finish
