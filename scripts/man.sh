#!/usr/bin/env bash
# Write the manual page fes.1 to standard output from docs/fes.1.in and the
# --help texts of a built fes, so the page and the help cannot drift:
#   scripts/man.sh build/fes > docs/fes.1
# The SYNOPSIS is every command's usage lines; COMMANDS holds every command's
# whole --help text, verbatim (as help2man does). tests/cli/man.sh checks that
# docs/fes.1 is what this script writes.
set -euo pipefail
fes=${1:?usage: scripts/man.sh FES [TEMPLATE]}
template=${2:-$(dirname "$0")/../docs/fes.1.in}
[[ -f $template ]] || { echo "man.sh: $template: no such file" >&2; exit 2; }

# The commands, in the order 'fes --help' lists them (help itself left out).
mapfile -t cmds < <("$fes" --help | sed -n '/^commands:/,/^$/{s/^  \([a-z][a-z]*\) .*/\1/p}' | grep -vx help)
[[ ${#cmds[@]} -gt 0 ]] || { echo "man.sh: '$fes --help' lists no command" >&2; exit 1; }

# troff-safe text: backslashes doubled, dashes as \-, a leading . or ' escaped.
roff() { sed -e 's/\\/\\e/g' -e 's/-/\\-/g' -e "s/^\\([.']\\)/\\\\\\&\\1/"; }

synopsis() {
  local c
  for c in "${cmds[@]}"; do
    echo ".nf"
    # The usage lines: from 'usage:' to the first blank line, without 'usage: '.
    "$fes" "$c" --help | sed -n '1,/^$/p' | sed -e '/^$/d' -e 's/^usage: //' \
      -e 's/^       //' | roff
    echo ".fi"
  done
}

# Commands with commands of their own (their usage lines are the parent's).
subs_of() { [[ $1 == study ]] && echo "width knee population"; return 0; }

commands() {
  local c s
  for c in "${cmds[@]}"; do
    echo ".SS fes $c"
    echo ".nf"
    "$fes" "$c" --help | roff
    echo ".fi"
    for s in $(subs_of "$c"); do
      echo ".SS fes $c $s"
      echo ".nf"
      "$fes" "$c" "$s" --help | roff
      echo ".fi"
    done
  done
}

version=$("$fes" --version | awk '{print $NF; exit}')
syn=$(synopsis)
com=$(commands)
while IFS= read -r line || [[ -n $line ]]; do
  case $line in
    @SYNOPSIS@) printf '%s\n' "$syn" ;;
    @COMMANDS@) printf '%s\n' "$com" ;;
    .TH*) printf '.TH FES 1 "2026" "fes %s" "fes manual"\n' "$version" ;;
    *) printf '%s\n' "$line" ;;
  esac
done < "$template"
