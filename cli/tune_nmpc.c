/*
 * tune_nmpc.c - `fes tune --controller nmpc`: the NMPC's rate and effort
 * weights by PSO in log space (fes_tune_nmpc), written as a JSON shaped
 * like the PID's tuning result (mse, cost, effort, mse_per_ref, on_bound,
 * refs, pso, settings, model, provenance) with w_rate and w_effort in
 * place of the gains, which `fes control --controller nmpc --w-rate W
 * --w-effort W` takes back.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>

#include <jansson.h>

#include "fes/tune.h"
#include "loop.h"
#include "knee.h"

int cli_tune_nmpc(const char *cmd, const cli_loop *l, const fes_ref *const *refs,
                  const char *const *ref_args, size_t n_refs, const fes_tune_options *to,
                  const char *variant, unsigned long long seed, const char *json)
{
    fes_error err;
    fes_error_clear(&err);
    fes_ofile of = {0};
    json_t *result = NULL;
    int rc;
    if ((rc = fes_ofile_open(&of, json, &err)) < 0) {
        cli_error(cmd, &err);
        return cli_exit_code(rc);
    }
    double t0 = cli_now_s();
    fes_tune_nmpc_result res;
    if ((rc = fes_tune_nmpc(&l->p, refs, n_refs, &l->ctl, to, NULL, NULL, &res, &err)) < 0) {
        fes_ofile_abort(&of);
        cli_error(cmd, &err);
        return cli_exit_code(rc);
    }
    double elapsed = cli_now_s() - t0;
    /* each reference's MSE at the tuned weights, as the PID's result has */
    json_t *per_ref = json_array(), *refs_j = json_array();
    fes_control_options o = l->ctl;
    o.w_rate = res.w_rate;
    o.w_effort = res.w_effort;
    fes_control *c = fes_control_alloc();
    for (size_t r = 0; r < n_refs; r++) {
        fes_control_metrics m;
        m.mse = (double)NAN;
        if (c && fes_control_set(c, &l->p, refs[r], &o, &err) >= 0 && fes_control_run(c) >= 0)
            fes_control_get_metrics(c, &m);
        json_array_append_new(per_ref, cli_num(m.mse));
        json_array_append_new(refs_j, json_string(ref_args[r]));
    }
    fes_control_free(c);
    json_t *settings = cli_loop_json(l);
    cli_nmpc_json(settings, &o);
    result = json_pack(
        "{s:s,s:f,s:f,s:I,s:o,s:o,s:o,s:o,s:{s:b,s:b},s:o,s:{s:[f,f],s:[f,f]},s:f,"
        "s:{s:s,s:I,s:I,s:I,s:I,s:I,s:f},s:o,s:o,s:o}",
        "controller", "nmpc", "w_rate", res.w_rate, "w_effort", res.w_effort, "horizon",
        (json_int_t)l->ctl.horizon, "mse", cli_num(res.score.mse), "cost",
        cli_num(res.score.cost), "effort", cli_num(res.score.effort), "mse_per_ref", per_ref,
        "on_bound", "w_rate", res.on_bound[0], "w_effort", res.on_bound[1], "refs", refs_j,
        "bounds_log10", "w_rate", FES_TUNE_NMPC_LOG_RATE_LO, FES_TUNE_NMPC_LOG_RATE_HI,
        "w_effort", FES_TUNE_NMPC_LOG_EFFORT_LO, FES_TUNE_NMPC_LOG_EFFORT_HI, "effort_weight",
        to->effort_weight, "pso", "variant", variant, "swarm", (json_int_t)to->swarm, "iters",
        (json_int_t)to->pso.max_iter, "runs", (json_int_t)to->runs, "seed", (json_int_t)seed,
        "evals", (json_int_t)res.evals, "time_s", elapsed, "settings", settings, "model",
        cli_loop_model_json(l), "provenance", cli_loop_provenance(l, seed));
    if (result && l->ctl.angle) /* the angle loop's cost, in deg^2 */
        fes_angle_result_json(result);
    if (!result || cli_json_put(&of, result) < 0) {
        json_decref(result);
        fes_ofile_abort(&of);
        cli_msg(cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    json_decref(result);
    if ((rc = fes_ofile_commit(&of, &err)) < 0) {
        cli_error(cmd, &err);
        return FES_EXIT_FAIL;
    }
    const char *unit = l->ctl.angle ? "deg^2" : "N^2";
    fprintf(stderr,
            "fes tune: NMPC w_rate %.6g %s, w_effort %.6g %s: mean MSE %.6g %s in %.3f s, "
            "%zu closed loops\n",
            res.w_rate, unit, res.w_effort, unit, res.score.mse, unit, elapsed, res.evals);
    for (int d = 0; d < FES_TUNE_NMPC_DIM; d++)
        if (res.on_bound[d])
            cli_msg(cmd, "note: %s sits on a bound of its search range (log10 %g to %g)",
                    d ? "w_effort" : "w_rate",
                    d ? FES_TUNE_NMPC_LOG_EFFORT_LO : FES_TUNE_NMPC_LOG_RATE_LO,
                    d ? FES_TUNE_NMPC_LOG_EFFORT_HI : FES_TUNE_NMPC_LOG_RATE_HI);
    return FES_EXIT_OK;
}
