/*
 * cmd_simulate.c - `fes simulate`: the force of a muscle model driven by a
 * pulse train, sampled on a uniform grid, as CSV.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "fes/control.h"
#include "fes/io.h"
#include "fes/joint_json.h"
#include "fes/noise.h"
#include "fes/record.h"
#include "fes/sim.h"

/* [ms] how long `simulate` runs on after the last pulse of a train whose
 * last segment is a pulse file: a second holds the force's fall to rest. */
#define SIMULATE_RELAX_MS 1000.0

/* 1 if the last segment of SPEC (segments split at commas) is file:PATH. */
static int last_is_file(const char *spec)
{
    const char *last = strrchr(spec, ',');
    last = last ? last + 1 : spec;
    return strncmp(last, "file:", 5) == 0;
}

static const char usage[] =
    "usage: fes simulate --model MODEL --train SPEC [--dt MS] [--sample MS]\n"
    "                    [--until MS] [--noise N --seed S] [--joint knee|FILE]\n"
    "                    [--angle DEG] [--i-ident MA] [-o OUT.csv]\n"
    "\n"
    "Integrate Ding's muscle model for a stimulation train and write the\n"
    "force as CSV: t_ms,cn,force_n (plus a_n_per_ms,tau1_ms,km with fatigue),\n"
    "one row every --sample ms from 0 to the end of the train. When the train's\n"
    "last segment is file:PATH (recorded pulses), the rows run on to its last\n"
    "pulse + 1000 ms, so the relaxation a recording shows is there (--until\n"
    "still decides when given; the train's own end does not change).\n"
    "\n"
    "  --model MODEL  preset (paper, ding2003, ding2003-fatigue, hmed2018,\n"
    "                 ding2007, ding2007-fatigue, marion2009, marion2009-fatigue,\n"
    "                 veltink1992, veltink1992-riener) or a JSON file\n"
    "                 {\"params\": {A, tau1, tau2, Km, R0, tau_c}}\n"
    "  --train SPEC   segments joined by commas: cftN:D (a pulse every N ms\n"
    "                 for D ms), vftN:D, dftN:D, rest:D, file:PATH (CSV\n"
    "                 t_ms[,alpha|current_ma][,width_us], absolute times);\n"
    "                 a pulse segment may end in :wUS, its pulses' width in us\n"
    "                 (cft30:1000:w300), which a width model (ding2007) needs\n"
    "  --dt MS        largest internal step (default: 1 ms, smaller for fast\n"
    "                 muscles; error below 1e-4 N); output times never depend on it\n"
    "  --sample MS    output interval (default 1)\n"
    "  --until MS     end time instead of the end of the train (or of its last\n"
    "                 file: pulse + 1000 ms)\n"
    "  --noise N      add white Gaussian noise of N newtons (sd) to force_n, to\n"
    "                 make a synthetic recording (cn stays exact)\n"
    "  --seed S       seed of the noise (default 1): same seed, same bytes\n"
    "  --joint J      the muscle drives a seated knee: the preset knee, or a JSON\n"
    "                 file with a joint block (docs/knee.md); adds the columns\n"
    "                 theta_deg,omega_deg_s,torque_nm after force_n\n"
    "  --angle DEG    hold the knee at DEG (flexion) for an angle-dependent model\n"
    "                 (marion2009) without a joint (default: its theta_ref)\n"
    "  --i-ident MA   the current alpha = 1 stands for (default 50 mA): a pulse\n"
    "                 file's current_ma plays as alpha = current / MA on a model\n"
    "                 without recruitment (fes record's files); a current-driven\n"
    "                 model (veltink1992) takes a cft/vft/dft segment's alpha x MA\n"
    "                 for its whole duration; its rows have a (and mu) for cn\n"
    "  -o FILE        output file (default: standard output); written only\n"
    "                 when the simulation succeeded\n"
    "\n"
    "example: fes simulate --model paper --train cft80:1000,rest:500,cft30:1000,rest:500 -o f.csv\n";

/* Writes v as printf's "%.10g" would into buf (>= 32 bytes); returns the
 * length. At one row a millisecond the CSV's text is most of the work, and
 * printf's exact conversion costs ten times the simulation. Exact too: the
 * 10 significant digits come from one long double product (error below
 * 1e-9 of a unit in the last digit, as the powers of ten used are exact in
 * long double), and printf itself writes any value whose rounding that
 * error could reach (a tie within 1e-6), -0, non-finite values and
 * magnitudes outside [1e-17, 1e17). The text is the same, byte for byte
 * (the CLI tests compare it, and data/virtual-subject is regenerated from
 * it). */
static int fmt_g10(char *buf, double v)
{
    static const long double p10[28] = {
        1e0L,  1e1L,  1e2L,  1e3L,  1e4L,  1e5L,  1e6L,  1e7L,  1e8L,  1e9L,
        1e10L, 1e11L, 1e12L, 1e13L, 1e14L, 1e15L, 1e16L, 1e17L, 1e18L, 1e19L,
        1e20L, 1e21L, 1e22L, 1e23L, 1e24L, 1e25L, 1e26L, 1e27L};
    if (v == 0 && !signbit(v)) {
        buf[0] = '0';
        buf[1] = '\0';
        return 1;
    }
    double a = fabs(v);
    if (!(a >= 1e-17 && a < 1e17))
        return snprintf(buf, 32, "%.10g", v);
    int e = (int)floor(log10(a));
    /* m = a 10^(9 - e), in [1e9, 1e10) unless log10 rounded across a power */
    int k = 9 - e;
    if (k < -27 || k > 27)
        return snprintf(buf, 32, "%.10g", v);
    long double x = k >= 0 ? (long double)a * p10[k] : (long double)a / p10[-k];
    if (x < 1e9L || x >= 1e10L) {
        /* log10 rounded across a power of ten */
        int d = x < 1e9L ? 1 : -1;
        e -= d;
        k += d;
        if (k < -27 || k > 27)
            return snprintf(buf, 32, "%.10g", v);
        x = k >= 0 ? (long double)a * p10[k] : (long double)a / p10[-k];
    }
    long double fl = floorl(x), fr = x - fl;
    /* the product's error is below 1e-9 here: nearer a tie than 1e-6, ask printf */
    if (fabsl(fr - 0.5L) < 1e-6L)
        return snprintf(buf, 32, "%.10g", v);
    unsigned long long m = (unsigned long long)fl + (fr > 0.5L);
    if (m >= 10000000000ULL) { /* rounded up to the next power of ten */
        m /= 10;
        e++;
    }
    char d[10];
    for (int i = 9; i >= 0; i--) {
        d[i] = (char)('0' + (int)(m % 10));
        m /= 10;
    }
    int nd = 10; /* significant digits without trailing zeros */
    while (nd > 1 && d[nd - 1] == '0')
        nd--;
    char *p = buf;
    if (v < 0)
        *p++ = '-';
    if (e >= -4 && e < 10) {
        if (e >= 0) {
            for (int i = 0; i <= e; i++)
                *p++ = d[i];
            if (nd > e + 1) {
                *p++ = '.';
                for (int i = e + 1; i < nd; i++)
                    *p++ = d[i];
            }
        } else {
            *p++ = '0';
            *p++ = '.';
            for (int i = 0; i < -e - 1; i++)
                *p++ = '0';
            for (int i = 0; i < nd; i++)
                *p++ = d[i];
        }
    } else {
        *p++ = d[0];
        if (nd > 1) {
            *p++ = '.';
            for (int i = 1; i < nd; i++)
                *p++ = d[i];
        }
        *p++ = 'e';
        int ae = e < 0 ? -e : e;
        *p++ = e < 0 ? '-' : '+';
        if (ae >= 100)
            *p++ = (char)('0' + ae / 100);
        *p++ = (char)('0' + ae / 10 % 10);
        *p++ = (char)('0' + ae % 10);
    }
    *p = '\0';
    return (int)(p - buf);
}

/* One CSV row of n values: each as %.10g, comma-separated, newline. */
static void put_row(FILE *fp, const double *v, int n)
{
    char line[10 * 32];
    size_t len = 0;
    for (int i = 0; i < n; i++) {
        if (i)
            line[len++] = ',';
        len += (size_t)fmt_g10(line + len, v[i]);
    }
    line[len++] = '\n';
    fwrite(line, 1, len, fp);
}

int cmd_simulate(int argc, char **argv)
{
    const char *cmd = "simulate";
    static const struct option longopts[] = {
        {"model", required_argument, NULL, 'm'}, {"train", required_argument, NULL, 't'},
        {"dt", required_argument, NULL, 'd'},    {"sample", required_argument, NULL, 's'},
        {"until", required_argument, NULL, 'u'}, {"output", required_argument, NULL, 'o'},
        {"noise", required_argument, NULL, 'n'}, {"seed", required_argument, NULL, 'S'},
        {"joint", required_argument, NULL, 'J'}, {"angle", required_argument, NULL, 'G'},
        {"i-ident", required_argument, NULL, 'I'},
        {"help", no_argument, NULL, 'h'},        {NULL, 0, NULL, 0}};
    cli_opts o = {.cmd = cmd, .shortopts = ":o:h", .longopts = longopts};
    const char *model = NULL, *spec = NULL, *out = "-", *joint = NULL;
    double angle = (double)NAN;
    double dt = 0.0, sample = 1.0, until = (double)NAN, sigma = 0.0;
    double i_ident = FES_CONTROL_I_IDENT_DEFAULT_MA;
    unsigned long long seed = 1;
    fes_noise *noise = NULL;
    int c, rc = FES_EXIT_USAGE;
    fes_train *tr = NULL;
    fes_train_lazy *lz = NULL;
    fes_ofile of = {0};
    fes_error err;
    fes_error_clear(&err);
    optind = 1;
    while ((c = cli_getopt(&o, argc, argv)) != -1) {
        switch (c) {
        case 'm': model = optarg; break;
        case 't': spec = optarg; break;
        case 'd':
            if (cli_double_min(cmd, "--dt", optarg, 0, 0, "ms", &dt) < 0)
                goto cleanup;
            break;
        case 's':
            if (cli_double_min(cmd, "--sample", optarg, 0, 0, "ms", &sample) < 0)
                goto cleanup;
            break;
        case 'u':
            if (cli_double_min(cmd, "--until", optarg, 0, 1, "ms", &until) < 0)
                goto cleanup;
            break;
        case 'n':
            if (cli_double_min(cmd, "--noise", optarg, 0, 1, "N", &sigma) < 0)
                goto cleanup;
            if (sigma > FES_NOISE_SIGMA_MAX) {
                /* force + noise would overflow to inf in the CSV */
                cli_msg(cmd, "--noise: %s must be <= %g N", optarg, FES_NOISE_SIGMA_MAX);
                goto cleanup;
            }
            break;
        case 'S':
            if (cli_u64(cmd, "--seed", optarg, &seed) < 0)
                goto cleanup;
            break;
        case 'J': joint = optarg; break;
        case 'I':
            if (cli_double_min(cmd, "--i-ident", optarg, 0, 0, "mA", &i_ident) < 0)
                goto cleanup;
            break;
        case 'G':
            if (cli_double(cmd, "--angle", optarg, &angle) < 0)
                goto cleanup;
            if (!(fabs(angle) <= 180)) {
                cli_msg(cmd, "--angle: %s must be within -180 and 180 deg", optarg);
                goto cleanup;
            }
            break;
        case 'o': out = optarg; break;
        case 'h': fputs(usage, stdout); return FES_EXIT_OK;
        default: goto cleanup;
        }
    }
    if (!model || !spec) {
        cli_msg(cmd, "%s is required; see 'fes simulate --help'", !model ? "--model" : "--train");
        goto cleanup;
    }
    {
        cli_files in, outs;
        cli_files_init(&in);
        cli_files_init(&outs);
        cli_files_add_model(&in, "--model", model);
        cli_files_add_spec(&in, "--train", spec);
        fes_joint jp;
        if (joint && fes_joint_preset(joint, &jp) != FES_OK)
            cli_files_add(&in, "--joint", joint);
        cli_files_add(&outs, "-o", out);
        if (cli_check_outputs(cmd, &outs, &in) != 0)
            goto cleanup;
    }
    fes_params p;
    if ((rc = cli_load_model(cmd, model, &p)) != 0)
        goto cleanup;
    if (joint) {
        if (fes_joint_resolve(joint, &p.joint, &err) < 0) {
            cli_error(cmd, &err);
            rc = FES_EXIT_USAGE;
            goto cleanup;
        }
        p.has_joint = 1;
    }
    if (!isnan(angle) && (!p.has_angle || p.has_joint)) {
        cli_msg(cmd, "--angle: %s", p.has_joint ? "the knee's angle is a state of the joint; "
                                                  "give its start as theta0_deg"
                                                : "the model does not depend on the angle "
                                                  "(no angle block)");
        rc = FES_EXIT_USAGE;
        goto cleanup;
    }
    /* The train as its segments (no array of pulses: a 10 min CFT30 has
     * 20,000); on any failure the array path below runs instead, so every
     * error message is the array path's. */
    fes_run run;
    if (getenv("FES_SIMULATE_ARRAY") == NULL && (lz = fes_train_lazy_alloc()) != NULL &&
        fes_train_lazy_parse(lz, spec, fes_pulses_read, NULL, &err) == FES_OK) {
        if (!p.has_recruitment && p.family != FES_FAMILY_VELTINK)
            fes_record_alpha_of_currents(lz->pulses, i_ident);
        double u = until;
        if (isnan(u) && last_is_file(spec))
            u = fmax(fes_train_lazy_end(lz), (lz->n ? lz->last_ms : 0.0) + SIMULATE_RELAX_MS);
        if (fes_run_init_lazy(&run, &p, lz, dt, sample, u, &err) != FES_OK) {
            fes_train_lazy_free(lz);
            lz = NULL;
        }
    } else {
        fes_train_lazy_free(lz);
        lz = NULL;
    }
    if (!lz) {
        fes_error_clear(&err);
        if (!(tr = fes_train_alloc())) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
        if ((rc = fes_train_from_spec(tr, spec, "--train", &err)) < 0) {
            cli_error(cmd, &err);
            rc = cli_exit_code(rc);
            goto cleanup;
        }
        if (!p.has_recruitment && p.family != FES_FAMILY_VELTINK)
            fes_record_alpha_of_currents(tr, i_ident);
        if (isnan(until) && last_is_file(spec)) {
            double last = tr->n ? tr->t_ms[tr->n - 1] : 0.0;
            until = fmax(tr->end_ms, last + SIMULATE_RELAX_MS);
        }
        if ((rc = fes_run_init(&run, &p, tr, dt, sample, until, &err)) < 0) {
            cli_error(cmd, &err);
            rc = cli_exit_code(rc);
            goto cleanup;
        }
    }
    if (sigma > 0 && !(noise = fes_noise_alloc(seed, sigma))) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    if ((rc = fes_ofile_open(&of, out, &err)) < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    if (!isnan(angle))
        fes_sim_hold_angle(&run.sim, angle);
    if (p.family == FES_FAMILY_VELTINK)
        fes_sim_set_i_ident(&run.sim, i_ident);
    /* t_ms, the muscle's own state (cn; Veltink's a and mu), force_n, the
     * joint's columns, the fatigue states */
    const int velt = p.family == FES_FAMILY_VELTINK, mu = velt && p.has_riener;
    fprintf(of.fp, "t_ms,%s,force_n%s%s\n", velt ? (mu ? "a,mu" : "a") : "cn",
            p.has_joint ? ",theta_deg,omega_deg_s,torque_nm" : "",
            p.has_fatigue && !velt ? ",a_n_per_ms,tau1_ms,km" : "");
    fes_sample row;
    while ((rc = fes_run_next(&run, &row)) == FES_CONTINUE) {
        double v[10];
        int n = 0;
        v[n++] = row.t_ms;
        v[n++] = velt ? row.act : row.cn;
        if (mu)
            v[n++] = row.mu;
        v[n++] = row.force_n + (noise ? fes_noise_draw(noise) : 0.0);
        if (p.has_joint) {
            v[n++] = row.theta_deg;
            v[n++] = row.omega_deg_s;
            v[n++] = row.torque_nm;
        }
        if (p.has_fatigue && !velt) {
            v[n++] = row.A;
            v[n++] = row.tau1_ms;
            v[n++] = row.Km;
        }
        put_row(of.fp, v, n);
    }
    if (rc < 0) {
        /* The failed sample is run.k (row is unset if the first one failed).
         * A step too long for the muscle is refused by fes_run_init, so the
         * cause is an overflow of the model itself. */
        cli_msg(cmd, "the simulation became non-finite at %.9g ms: the parameters are too "
                     "extreme (the force or the calcium overflows)",
                (double)run.k * sample);
        fes_ofile_abort(&of);
        rc = FES_EXIT_USAGE;
        goto cleanup;
    }
    if ((rc = fes_ofile_commit(&of, &err)) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    rc = FES_EXIT_OK;
cleanup:
    fes_ofile_abort(&of);
    fes_noise_free(noise);
    fes_train_free(tr);
    fes_train_lazy_free(lz);
    return rc;
}
