# fes record on the simulated rig, ScienceMode 4 (device_record_sm2.sh).
RECORD_PROTO=sm4 source "$(dirname "$0")/device_record_sm2.sh"
