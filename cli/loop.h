/*
 * loop.h - the options `fes control` and `fes tune` share: the muscle, the
 * pulse period, the amplitude limits and the controller variant, i.e.
 * everything that defines the closed loop but the gains and the reference.
 * Tuning must run the loop the controller will run in, so both commands
 * parse these with the same code and the same defaults.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_LOOP_H
#define FES_CLI_LOOP_H

#include <math.h>
#include <stddef.h>

#include "cli.h"
#include "fes/control.h"
#include "fes/io.h"

/* NAN is a float: this avoids -Wdouble-promotion noise. */
#ifndef CLI_NAN
#define CLI_NAN ((double)NAN)
#endif

/* The long options of the loop, to splice into a command's table. The
 * command's own options must use other val characters. */
/* Option values of the shared loop options that are not letters, so that
 * a command's own letters cannot collide with them. */
/* The default --pulse-width [us] (fes/limits.h). */
#define CLI_PULSE_WIDTH_DEFAULT_US FES_LIMIT_WIDTH_DEFAULT_US

#define CLI_OPT_INTEGRAL 200
#define CLI_OPT_ACTUATE 201
#define CLI_OPT_CURRENT 202
#define CLI_OPT_WIDTH_MIN 203
#define CLI_OPT_WIDTH_MAX 204

#define CLI_LOOP_LONGOPTS                                                                   \
    {"model", required_argument, NULL, 'm'}, {"period", required_argument, NULL, 'P'},     \
        {"alpha-max", required_argument, NULL, 'A'},                                       \
        {"alpha-min", required_argument, NULL, 'a'},                                       \
        {"anti-windup", required_argument, NULL, 'W'}, {"kb", required_argument, NULL, 'k'}, \
        {"derivative", required_argument, NULL, 'D'},                                      \
        {"integral", required_argument, NULL, CLI_OPT_INTEGRAL},                           \
        {"i-ident", required_argument, NULL, 'I'}, {"i-max", required_argument, NULL, 'X'}, \
        {"rate-max", required_argument, NULL, 'R'},                                        \
        {"soft-start", required_argument, NULL, 'S'},                                      \
        {"delay", required_argument, NULL, 'd'}, {"noise", required_argument, NULL, 'n'},  \
        {"dt", required_argument, NULL, 't'},                                              \
        {"actuate", required_argument, NULL, CLI_OPT_ACTUATE},                             \
        {"current", required_argument, NULL, CLI_OPT_CURRENT},                             \
        {"width-min", required_argument, NULL, CLI_OPT_WIDTH_MIN},                         \
        {"width-max", required_argument, NULL, CLI_OPT_WIDTH_MAX}

/* The predictive controller's options (fes control, fes tune, fes run). */
#define CLI_OPT_CONTROLLER 220
#define CLI_OPT_HORIZON 221
#define CLI_OPT_W_RATE 222
#define CLI_OPT_W_EFFORT 223
#define CLI_NMPC_LONGOPTS                                                   \
    {"controller", required_argument, NULL, CLI_OPT_CONTROLLER},           \
        {"horizon", required_argument, NULL, CLI_OPT_HORIZON},             \
        {"w-rate", required_argument, NULL, CLI_OPT_W_RATE},               \
        {"w-effort", required_argument, NULL, CLI_OPT_W_EFFORT}
/* Help lines of --controller, --horizon, --w-rate, --w-effort. */
extern const char cli_nmpc_help[];

typedef struct cli_nmpc {
    int nmpc;            /* --controller nmpc */
    size_t horizon;      /* [pulses] */
    double w_rate;       /* [N^2] */
    double w_effort;     /* [N^2] */
    const char *weight;  /* the first weight option given, or NULL */
    int horizon_given, w_rate_given; /* else the loop's defaults
                                        (fes_control_nmpc_defaults) */
} cli_nmpc;

/* The defaults (pid; the NMPC's horizon and weights of fes/nmpc.h). */
void cli_nmpc_init(cli_nmpc *n);
/* As cli_loop_option, for CLI_NMPC_LONGOPTS. */
int cli_nmpc_option(cli_nmpc *n, const char *cmd, int c, const char *arg);
/* After the option loop: a weight without --controller nmpc is refused
 * (returns the exit code after one line), else the choice goes into o
 * (controller, horizon, weights; what was not given, the defaults of o's
 * loop: set o->angle and o->period_ms first) and 0 is returned. */
int cli_nmpc_finish(const cli_nmpc *n, const char *cmd, fes_control_options *o);
/* settings.controller, horizon, w_rate, w_effort (null for the PID) into
 * the JSON object settings (json_t *). */
void cli_nmpc_json(void *settings, const fes_control_options *o);
/* {"median", "p99", "max"} of v[0..n) [us] (sorted in place; nulls for
 * n = 0), as a JSON object (json_t *): the decision_us of the JSONs. */
void *cli_decision_json(double *v, size_t n);

/* Help lines of the loop options (for a command's usage text). */
extern const char cli_loop_help[];

typedef struct cli_loop {
    const char *model;
    double period_ms;    /* NaN until given */
    double alpha_max;    /* NaN: from the current limits */
    double alpha_min;
    double kb;
    double i_ident_ma, i_max_ma;
    int anti_windup;     /* fes_pid_anti_windup, or -1 for the default */
    int derivative;      /* fes_pid_derivative, or -1 for the default */
    int integral;        /* fes_pid_integral, or -1 for the default */
    double rate_max;
    size_t soft_start, delay;
    double noise_sd;
    unsigned long long noise_seed;
    double dt_ms;
    int actuate_width;   /* --actuate width */
    double current_ma;   /* --current: NaN for the --i-ident current */
    double width_min_us, width_max_us;
    /* filled by cli_loop_finish */
    fes_params p;
    fes_control_options ctl;
} cli_loop;

/* The defaults (nothing given yet). */
void cli_loop_init(cli_loop *l);

/* Consume option c with argument arg if it is a loop option: returns 1 when
 * taken, -1 when taken but bad (message printed), 0 when not a loop option. */
int cli_loop_option(cli_loop *l, const char *cmd, int c, const char *arg);

/* After the option loop: check --model and --period, load the model and
 * build l->ctl (gains left at Table 1). Returns 0, or the exit code after
 * printing one line. */
int cli_loop_finish(cli_loop *l, const char *cmd);

/* A new JSON object (json_t *) describing the loop settings. */
void *cli_loop_json(const cli_loop *l);

/* The model as {"params": {...}, [fatigue], [recruitment]} (json_t *). */
void *cli_loop_model_json(const cli_loop *l);

/* Provenance (cli_provenance) with the model and a seed added. */
void *cli_loop_provenance(const cli_loop *l, unsigned long long seed);


/* Serialise json (json_t *) into an open output, as fes_json_write_file
 * does. Returns 0, or -1 when out of memory. */
int cli_json_put(fes_ofile *of, const void *json);

/* The files a closed-loop command reads: --model (unless a preset), --gains
 * (if a file), --ref's file:, for cli_check_outputs. */
void cli_loop_inputs(cli_files *in, const cli_loop *l, const char *gains, const char *ref);

/* --gains: KP,KI,KD or a JSON file with Kp, Ki, Kd (in cmd_control.c).
 * Prints the error and returns -1, or 0. */
int cli_parse_gains(const char *cmd, const char *arg, fes_pid_gains *out);

/* Name of an anti-windup mode / derivative mode / integral / fault, for
 * messages and JSON. */
const char *cli_anti_windup_name(int aw);
const char *cli_derivative_name(int der);
const char *cli_integral_name(int in);
const char *cli_fault_name(int fault);

/* fes tune --controller nmpc (cli/tune_nmpc.c): tune the NMPC's weights on
 * refs with the loop l and the search to, write the JSON to json. Returns
 * the exit code (messages printed). */
struct fes_tune_options;
int cli_tune_nmpc(const char *cmd, const cli_loop *l, const fes_ref *const *refs,
                  const char *const *ref_args, size_t n_refs,
                  const struct fes_tune_options *to, const char *variant,
                  unsigned long long seed, const char *json);

#endif
