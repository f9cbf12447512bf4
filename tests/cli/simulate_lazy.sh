# fes simulate plays a train from its segments (no array of pulses); the
# CSV is byte for byte the array path's (FES_SIMULATE_ARRAY=1, the path
# every error falls back to), and so is every error message: trains with
# rests, widths (:wUS), every periodic kind and pulse files.
source "$(dirname "$0")/lib.bash"

{ echo "t_ms,alpha"; for i in $(seq 0 19); do echo "$((1000 + i * 25)),0.$((i % 9 + 1))"; done; } >alpha.csv
{ echo "t_ms,width_us"; for i in $(seq 0 9); do echo "$((600 + i * 40)).5,$((100 + 10 * i))"; done; } >width.csv
{ echo "t_ms,current_ma"; for i in $(seq 0 14); do echo "$((150 + i * 20)),$((20 + i))"; done; } >current.csv

# same_csv MODEL SPEC [options...]: both paths succeed with the same bytes
same_csv() {
  local model=$1 spec=$2; shift 2
  expect_ok "$FES" simulate --model "$model" --train "$spec" "$@" -o lazy.csv
  expect_ok env FES_SIMULATE_ARRAY=1 "$FES" simulate --model "$model" --train "$spec" "$@" -o array.csv
  cmp -s lazy.csv array.csv || fail "$model $spec $*: the lazy and the array path differ"
}
# same_error MODEL SPEC: both paths fail with exit 2 and the same message
same_error() {
  local model=$1 spec=$2
  "$FES" simulate --model "$model" --train "$spec" -o bad.csv 2>lazy.err
  local r1=$?
  FES_SIMULATE_ARRAY=1 "$FES" simulate --model "$model" --train "$spec" -o bad.csv 2>array.err
  local r2=$?
  [[ $r1 -eq 2 && $r2 -eq 2 ]] || fail "$model $spec: exit $r1 (lazy) and $r2 (array), expected 2"
  cmp -s lazy.err array.err || fail "$model $spec: '$(cat lazy.err)' vs '$(cat array.err)'"
  no_file bad.csv
}

for model in paper ding2003-fatigue; do
  same_csv $model cft30:600000 --sample 1000
  same_csv $model cft80:1000,rest:500,cft30:1000,rest:500
  same_csv $model rest:0.1,dft13.7:1000,rest:0.3,vft33.3:500,dft7.1:300.3 --sample 0.25
  same_csv $model cft30:1000,file:alpha.csv,rest:200,cft40:500
  same_csv $model cft30:900,file:alpha.csv
  same_csv $model file:alpha.csv --until 1200 --sample 3
done
same_csv ding2007 cft30:1000:w300,rest:500,vft40:600:w0,dft50:400:w250.5
same_csv ding2007 cft50:500:w200,file:width.csv,rest:10,cft30:300:w150 --sample 0.5
same_csv hmed2018 rest:100,file:current.csv,rest:50,cft40:400
same_csv paper cft30:100000 --noise 2 --seed 7

same_error ding2007 cft30:1000:w300,cft40:200
same_csv paper rest:100,file:current.csv  # currents as alpha = I / --i-ident
same_error paper file:alpha.csv,cft30:100
same_error paper cft30:100,file:alpha.csv,file:alpha.csv
same_error paper cft30:100,file:nope.csv
same_error paper rest:1e7,cft1e-9:1e-8
finish
