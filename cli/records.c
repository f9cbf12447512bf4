/*
 * records.c - see records.h.
 *
 * SPDX-License-Identifier: MIT
 */
#include "records.h"

#include <math.h>
#include <string.h>

#include "cli.h"
#include "fes/control.h"
#include "fes/motion.h"
#include "fes/names.h"
#include "fes/options.h"
#include "fes/record.h"

void cli_records_init(cli_records *r)
{
    memset(r, 0, sizeof *r);
    fes_series_options_init(&r->opt);
    r->opt.time_col_hint = "--time-col";
    r->opt.force_col_hint = "--force-col";
    r->baseline = FES_BASELINE_NONE;
    r->i_ident_ma = FES_CONTROL_I_IDENT_DEFAULT_MA;
}

int cli_records_option(cli_records *r, const char *cmd, int c, const char *arg, int allow_fit)
{
    switch (c) {
    case 'D':
        if (r->ndata == CLI_MAX_RECORDS) {
            cli_msg(cmd, "--data: at most %d recordings", CLI_MAX_RECORDS);
            return -1;
        }
        r->data_path[r->ndata++] = arg;
        return 1;
    case 'T':
        if (r->nspec == CLI_MAX_RECORDS) {
            cli_msg(cmd, "--train: at most %d trains", CLI_MAX_RECORDS);
            return -1;
        }
        r->spec[r->nspec++] = arg;
        return 1;
    case 'A': return cli_double_min(cmd, "--i-ident", arg, 0, 0, "mA", &r->i_ident_ma) < 0 ? -1 : 1;
    case 'c': r->opt.time_col = arg; return 1;
    case 'f': r->opt.force_col = arg; return 1;
    case 'U':
        if (fes_time_unit_parse(arg, &r->opt.time_scale) < 0) {
            cli_msg(cmd, "--time-unit: '%s' is not s or ms", arg);
            return -1;
        }
        return 1;
    case 'B': {
        fes_baseline b;
        if (fes_baseline_parse(arg, &b) < 0 || b == FES_BASELINE_VALUE) {
            if (cli_double(cmd, "--baseline", arg, &r->baseline_value) < 0)
                return -1;
            b = FES_BASELINE_VALUE;
        } else if (b == FES_BASELINE_FIT && !allow_fit) {
            cli_msg(cmd, "--baseline fit is for identify; give none, pre or a value in N");
            return -1;
        }
        r->baseline = b;
        return 1;
    }
    default: return 0;
    }
}

int cli_records_load(cli_records *r, const char *cmd)
{
    fes_error err;
    if (r->ndata == 0) {
        cli_msg(cmd, "--data is required; see 'fes %s --help'", cmd);
        return FES_EXIT_USAGE;
    }
    if (r->ndata != r->nspec) {
        cli_msg(cmd, "%zu --data but %zu --train: give one --train per --data", r->ndata,
                r->nspec);
        return FES_EXIT_USAGE;
    }
    r->n = r->ndata;
    for (size_t i = 0; i < r->n; i++) {
        int rc = r->angle ? fes_angle_series_read(r->data_path[i], &r->opt, &r->data[i], &err)
                          : fes_series_read(r->data_path[i], &r->opt, &r->data[i], &err);
        if (rc < 0) {
            cli_error(cmd, &err);
            return cli_exit_code(rc);
        }
        if (!(r->train[i] = fes_train_alloc())) {
            cli_msg(cmd, "out of memory");
            return FES_EXIT_FAIL;
        }
        if ((rc = fes_train_from_spec(r->train[i], r->spec[i], "--train", &err)) < 0) {
            cli_error(cmd, &err);
            return cli_exit_code(rc);
        }
        if (!r->keep_currents)
            fes_record_alpha_of_currents(r->train[i], r->i_ident_ma);
        fes_series *s = r->data[i];
        const fes_train *tr = r->train[i];
        if (r->angle) {
            if (fes_angle_record_check(r->data_path[i], tr, s->t_ms, s->force_n, s->n, &err) < 0) {
                cli_error(cmd, &err);
                return FES_EXIT_USAGE;
            }
            continue;
        }
        if (tr->n == 0) {
            cli_msg(cmd, "--train '%s' (for %s) has no pulse", r->spec[i], r->data_path[i]);
            return FES_EXIT_USAGE;
        }
        double b = 0.0;
        if ((rc = fes_record_prepare(s, tr, r->baseline, r->baseline_value, fes_option_cli_name,
                                     &b, &err)) < 0) {
            cli_error(cmd, &err);
            return FES_EXIT_USAGE;
        }
        r->baseline_n[i] = b;
    }
    return 0;
}

int cli_records_check_json(const cli_records *r, const char *cmd, const char *model,
                           const char *json_path)
{
    cli_files in, outs;
    cli_files_init(&in);
    cli_files_init(&outs);
    cli_files_add_model(&in, "--model", model);
    for (size_t i = 0; i < r->ndata; i++)
        cli_files_add(&in, "--data", r->data_path[i]);
    for (size_t i = 0; i < r->nspec; i++)
        cli_files_add_spec(&in, "--train", r->spec[i]);
    cli_files_add(&outs, "--json", json_path);
    return cli_check_outputs(cmd, &outs, &in);
}

void cli_records_release(cli_records *r)
{
    for (size_t i = 0; i < CLI_MAX_RECORDS; i++) {
        fes_series_free(r->data[i]);
        fes_train_free(r->train[i]);
        r->data[i] = NULL;
        r->train[i] = NULL;
    }
}
