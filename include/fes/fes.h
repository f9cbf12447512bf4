/*
 * fes/fes.h - the whole fes library in one include: the Ding muscle model,
 * pulse trains, the simulator, PSO, identification, the controller step (the
 * PID and the NMPC with its state estimator), the closed loop and its
 * tuning, the real-time session and its line protocol, the stimulators
 * (ScienceMode codecs, hard limits, the serial transport), noise, files
 * (CSV, JSON, the model file), the name tables of the choices and the
 * fatigue/robustness study. Each header documents its module (the layers:
 * docs/architecture.md); an embedded stimulator needs only model.h,
 * train.h, sim.h and pid.h.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_FES_H
#define FES_FES_H

#include "fes/base.h"
#include "fes/control.h"
#include "fes/ctl.h"
#include "fes/design.h"
#include "fes/estimator.h"
#include "fes/identify.h"
#include "fes/io.h"
#include "fes/json.h"
#include "fes/limits.h"
#include "fes/model.h"
#include "fes/model_json.h"
#include "fes/motion.h"
#include "fes/names.h"
#include "fes/nmpc.h"
#include "fes/noise.h"
#include "fes/pid.h"
#include "fes/plant.h"
#include "fes/proto.h"
#include "fes/pso.h"
#include "fes/result_json.h"
#include "fes/ref.h"
#include "fes/sciencemode.h"
#include "fes/serial.h"
#include "fes/session.h"
#include "fes/sim.h"
#include "fes/stats.h"
#include "fes/stim.h"
#include "fes/study.h"
#include "fes/study_protocol.h"
#include "fes/subject.h"
#include "fes/text.h"
#include "fes/train.h"
#include "fes/tune.h"

#endif /* FES_FES_H */
