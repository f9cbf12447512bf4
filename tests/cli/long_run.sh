# A one-hour 50 Hz simulation (fes simulate --train cft20:3600000) runs in
# constant memory and writes every row, finite.
source "$(dirname "$0")/lib.bash"

# The train itself is an array (16 bytes a pulse: 2.9 MB for the hour, 0.5
# MB for 10 minutes); nothing else may grow with the length of the run. So
# the peak RSS of an hour's pulses with 50 more minutes of samples (the
# same pulses, --until) equals the 10 minutes', and a full hour's exceeds
# it by the pulses' arrays alone.
rss() { /usr/bin/time -f %M "$FES" simulate --model paper "$@" 2>&1 >/dev/null | tail -1; }
if [[ -n ${FES_WRAP:-} ]] || ldd "$FES" 2>/dev/null | grep -q libasan || [[ ! -x /usr/bin/time ]]; then
  # memcheck or ASan measure themselves: run a scaled hour for their checks
  expect_ok "$FES" simulate --model ding2003-fatigue --train "cft20:$(scaled 3600000 60000)" -o /dev/null
  [[ -x /usr/bin/time ]] || echo "limits: /usr/bin/time missing: memory not measured"
else
  m10=$(rss --train cft20:600000 -o /dev/null)
  m10x=$(rss --train cft20:600000 --until 3600000 -o /dev/null)
  m60=$(rss --train cft20:3600000 -o hour.csv)
  rows=$(wc -l <hour.csv)
  [[ $rows -eq 3600002 ]] || fail "the hour has $rows lines, expected 3600002"
  grep -Eqiw 'nan|inf' hour.csv && fail "the hour holds nan or inf"
  rm -f hour.csv
  echo "limits: peak RSS 10 min $m10 KB, 10 min of pulses + 50 min $m10x KB, 60 min $m60 KB"
  awk -v a="$m10" -v b="$m10x" 'BEGIN{exit !(b - a <= 256)}' ||
    fail "50 more minutes of samples took $((m10x - m10)) KB"
  # 150000 more pulses: 2.4 MB of train (times and scales), with slack for
  # the arrays' doubling
  awk -v a="$m10" -v b="$m60" 'BEGIN{exit !(b - a <= 150000 * 16 * 1.6 / 1024 + 512)}' ||
    fail "an hour took $((m60 - m10)) KB more than 10 minutes"
fi
finish
