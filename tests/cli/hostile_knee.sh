# fes simulate --joint/--angle and the model file's joint and angle blocks:
# the catalogue of bad inputs (tests/cli/hostile.bash).
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

hostile_setup simulate -o=force.csv
accept --model ding2003 --train cft30:200 --joint knee
accept --model marion2009 --train cft30:200 --angle 40

m='{"params": {"A": 3, "tau1": 50, "tau2": 120, "Km": 0.1}, '
row() { printf '%s%s}\n' "$m" "$2" >"$1"; }
row j_unknown.json '"joint": {"mass": 4}'
row j_neg.json '"joint": {"mass_kg": -4}'
row j_str.json '"joint": {"hip_deg": "90"}'
row j_type.json '"joint": {"type": "elbow"}'
row j_both.json '"joint": {"moment_arm_m": 0.04, "moment_arm_cubic_m": [0.05, 0, 0, 0]}'
row j_cubic3.json '"joint": {"moment_arm_cubic_m": [0.05, 0, 0]}'
row j_cubicneg.json '"joint": {"moment_arm_cubic_m": [-0.05, 0, 0, 0]}'
row j_obj.json '"joint": 3'
row j_omega.json '"joint": {"omega0_deg_s": 1e9}'
row j_theta.json '"joint": {"theta0_deg": 400}'
row a_unknown.json '"angle": {"a": 0, "b": 0, "ref": 90}'
row a_missing.json '"angle": {"a": 0}'
row a_ref.json '"angle": {"a": 0, "b": 0, "theta_ref_deg": 1e6}'
reject json "j_unknown.json: joint: unknown key 'mass'" --model j_unknown.json --train cft30:200
reject json "j_neg.json: joint: mass_kg = -4: must be > 0" --model j_neg.json --train cft30:200
reject json "j_str.json: joint: 'hip_deg' must be a number" --model j_str.json --train cft30:200
reject json "j_type.json: joint: 'type' must be \"knee\"" --model j_type.json --train cft30:200
reject json "j_both.json: joint: 'moment_arm_m' and 'moment_arm_cubic_m'" --model j_both.json --train cft30:200
reject json "j_cubic3.json: joint: 'moment_arm_cubic_m' must be an array of 4" --model j_cubic3.json --train cft30:200
reject json "j_cubicneg.json: joint: moment_arm_cubic_m gives r = -0.05 m" --model j_cubicneg.json --train cft30:200
reject json "j_obj.json: 'joint' must be an object" --model j_obj.json --train cft30:200
reject json "j_omega.json: joint: omega0_deg_s = 1e\\+09: must be <= 100000" --model j_omega.json --train cft30:200
reject json "j_theta.json: joint: theta0_deg = 400: must be <= 180" --model j_theta.json --train cft30:200
reject json "a_unknown.json: angle: unknown key 'ref'" --model a_unknown.json --train cft30:200
reject json "a_missing.json: angle: missing 'b'" --model a_missing.json --train cft30:200
reject json "a_ref.json: angle: theta_ref_deg = 1000000: must be finite" --model a_ref.json --train cft30:200

# --joint: a block alone or {"joint": ...}, its errors naming the file
printf '{"damping": 1}\n' >jb.json
printf '{"joint": {"passive_scale": -1}}\n' >jn.json
printf '{"joint": {"mass_kg": 4,}}\n' >jsyn.json
reject json "jb.json: joint: unknown key 'damping'" --model ding2003 --train cft30:200 --joint jb.json
reject json "jn.json: joint: passive_scale = -1: must be >= 0" --model ding2003 --train cft30:200 --joint jn.json
reject json "jsyn.json" --model ding2003 --train cft30:200 --joint jsyn.json
reject option "'elbow' is neither a joint preset \\(knee\\) nor a file" --model ding2003 --train cft30:200 --joint elbow
reject json "nope/j.json" --model ding2003 --train cft30:200 --joint nope/j.json

# --angle
reject option "--angle: the model does not depend on the angle" --model ding2003 --train cft30:200 --angle 40
reject option "--angle: the knee's angle is a state of the joint" --model marion2009 --train cft30:200 --joint knee --angle 40
reject option "--angle: 200 must be within -180 and 180 deg" --model marion2009 --train cft30:200 --angle 200
reject option "--angle" --model marion2009 --train cft30:200 --angle nan
reject option "--angle" --model marion2009 --train cft30:200 --angle 4x

# Veltink's family
v='{"params": {"family": "veltink1992", "Ta_ms": 260, "I_th_ma": 20, "I_sat_ma": 60, "Fmax_n": 350}'
printf '%s, "riener": {"mu_min": 0.2, "T_fat_ms": 1}}\n' "$v" >v_miss.json
printf '%s, "riener": {"mu_min": 0.2, "T_fat_ms": 1, "T_rec_ms": 1, "x": 1}}\n' "$v" >v_unk.json
printf '%s, "width": {"a_scale": 1, "pd0_us": 1, "pdt_us": 1}}\n' "$v" >v_width.json
printf '{"params": {"family": "veltink1992", "Ta_ms": 0, "I_th_ma": 20, "I_sat_ma": 60, "Fmax_n": 350}}\n' >v_ta.json
printf '{"params": {"family": "veltink1992", "Ta_ms": 1, "I_th_ma": 20, "I_sat_ma": 60}}\n' >v_f.json
printf '{"params": {"family": 3}}\n' >v_fam.json
reject json "v_miss.json: riener: missing 'T_rec_ms'" --model v_miss.json --train cft30:200
reject json "v_unk.json: riener: unknown key 'x'" --model v_unk.json --train cft30:200
reject json "v_width.json: 'width' is a block of Ding's family" --model v_width.json --train cft30:200
reject json "v_ta.json: Ta_ms = 0 ms: must be finite and > 0" --model v_ta.json --train cft30:200
reject json "v_f.json: params: missing 'Fmax_n'" --model v_f.json --train cft30:200
reject json "v_fam.json: params: 'family' must be" --model v_fam.json --train cft30:200
reject option "--i-ident" --model veltink1992 --train cft30:200 --i-ident -5

# outputs
printf '{"joint": {}}\n' >jk.json
protect jk.json
reject_out output "-o 'jk.json' is also an input \\(--joint 'jk.json'\\)" --model ding2003 --train cft30:200 --joint jk.json -o jk.json
hostile_finish
