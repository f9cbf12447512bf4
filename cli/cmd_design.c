/*
 * cmd_design.c - `fes design`: the identification trains that carry the
 * most information about a muscle's parameters (D-optimal design,
 * fes/design.h), against the protocols a lab would otherwise record.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <jansson.h>

#include "cli.h"
#include "design_given.h"
#include "fes/design.h"
#include "fes/identify.h"
#include "fes/io.h"
#include "fes/json.h"
#include "plot.h"

#define PAPER_PROTOCOL "cft80:1000,rest:500,cft30:1000,rest:500"
/* on a width model the paper's protocol needs a width: the family's middle */
#define PAPER_PROTOCOL_W "cft80:1000:w300,rest:500,cft30:1000:w300,rest:500"
#define MAX_COMPARE 16

static const char usage[] =
    "usage: fes design --model MODEL --budget MS [--free SET] [--fix NAME=V,...]\n"
    "                  [--noise SD] [--rest MS] [--ipi-min MS] [--doublets on|off]\n"
    "                  [--force-max N] [--fatigue-max F] [--given DIR] [--compare SPEC ...]\n"
    "                  [--json OUT.json] [--out DIR] [--plot FILE.png|FILE.svg]\n"
    "\n"
    "Propose the identification trains, together at most --budget ms of train time,\n"
    "whose recordings determine the model's free parameters best: the plan that\n"
    "maximises the D-criterion, log det of the Fisher information / p, of the force\n"
    "on the 1 ms grid under white noise, in the parameters' log coordinates.\n"
    "Candidates: constant-frequency trains (pulse interval 10-100 ms, 200-2000 ms\n"
    "long), each with or without a starting doublet (vftN:D), each its own\n"
    "recording with 500 ms of relaxation; on a width model, widths 100-500 us.\n"
    "Prints the plan and the predicted standard error of each parameter, beside\n"
    "the same for the --compare protocols (default the paper's, one recording).\n"
    "\n"
    "  --model MODEL   where the information is taken: preset or model file\n"
    "  --budget MS     total train time of the plan (>= 200); the rests between\n"
    "                  recordings and each one's relaxation do not count\n"
    "  --free SET      4: A,tau1,tau2,Km (default); 5: and R0; 6: and tau_c; or\n"
    "                  names (a_scale, pd0, pdt for a width model, tau_fat for a\n"
    "                  fatigue model); every one must be positive\n"
    "  --fix NAME=V    hold parameters at values (e.g. Km=0.9,tau2=300)\n"
    "  --r0-tie        R0 follows Km (R0 = Km + 1.04), as fes identify holds it;\n"
    "                  default: R0 held at the model's value unless free\n"
    "  --noise SD      white noise of the force recordings (default 2 N)\n"
    "  --rest MS       between recordings (default 2000; for the fatigue limit)\n"
    "  --ipi-min MS    least pulse interval (default 10; a doublet's 5 ms excepted)\n"
    "  --doublets on|off   candidates with a starting doublet (default on)\n"
    "  --force-max N   most predicted peak force of any train (default none)\n"
    "  --fatigue-max F with a fatigue model: most predicted loss of A over the\n"
    "                  plan, a fraction (default 0.1)\n"
    "  --given DIR     recordings already made (DIR/manifest.json): fit them, and\n"
    "                  design the next trains at that fit, given what they determine\n"
    "  --compare SPEC  a protocol to compare (repeatable: each its own recording;\n"
    "                  default the paper's " PAPER_PROTOCOL ",\n"
    "                  at 300 us on a width model)\n"
    "  --json FILE     the plan, the predicted se, correlations and the comparison\n"
    "  --out DIR       write DIR/plan.json, the plan fes record --plan plays\n"
    "  --plot FILE     the information each train adds (.png or .svg, by gnuplot)\n"
    "  --dt MS         largest simulation step (default: as fes simulate)\n"
    "  -q, --quiet     no table on standard output\n";

typedef struct dargs {
    const char *model, *free_arg, *fix_arg, *given, *json, *out, *plot;
    const char *compare[MAX_COMPARE];
    size_t ncompare;
    int r0_tie, quiet;
    double dt;
    int fatigue_given;
    fes_design_options o;
} dargs;

/* --free and --fix into which[] and the model's held values. */
static int parse_params(const char *cmd, dargs *a, fes_params *p, int *which, size_t *n)
{
    int fixed[FES_IP_COUNT] = {0};
    char buf[1024], *items[64];
    *n = 0;
    if (a->fix_arg) {
        int nf = cli_split(cmd, "--fix", a->fix_arg, buf, sizeof buf, items, 64);
        if (nf < 0)
            return -1;
        for (int k = 0; k < nf; k++) {
            char *eq = strchr(items[k], '=');
            int i = eq ? (*eq = '\0', fes_iparam_index(items[k])) : -2;
            double v;
            if (i == -2 || i < 0 || i == FES_IP_OFFSET || fixed[i]) {
                cli_msg(cmd, "--fix: '%s' is %s", items[k],
                        i == -2   ? "not NAME=VALUE"
                        : i < 0   ? "not a parameter"
                        : fixed[i] ? "given twice"
                                   : "not a model parameter");
                return -1;
            }
            if (cli_double(cmd, "--fix", eq + 1, &v) < 0)
                return -1;
            fixed[i] = 1;
            fes_iparam_set(p, i, v, NULL);
        }
    }
    static const int order[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_R0,
                                FES_IP_TAU_C};
    const char *f = a->free_arg;
    if (strcmp(f, "4") == 0 || strcmp(f, "5") == 0 || strcmp(f, "6") == 0) {
        for (int j = 0; j < f[0] - '0'; j++)
            if (!fixed[order[j]])
                which[(*n)++] = order[j];
    } else {
        int nt = cli_split(cmd, "--free", f, buf, sizeof buf, items, FES_IP_COUNT);
        if (nt < 0)
            return -1;
        for (int k = 0; k < nt; k++) {
            int i = fes_iparam_index(items[k]);
            if (i < 0 || fixed[i]) {
                cli_msg(cmd, "--free: '%s' is %s", items[k],
                        i < 0 ? "not a parameter (4, 5, 6 or names such as A,tau1)"
                              : "also held by --fix");
                return -1;
            }
            which[(*n)++] = i;
        }
    }
    if (*n == 0) {
        cli_msg(cmd, "--free: no free parameter left (every one is held by --fix)");
        return -1;
    }
    int r0_free = 0;
    for (size_t k = 0; k < *n; k++)
        r0_free |= which[k] == FES_IP_R0;
    a->r0_tie = a->r0_tie && !r0_free && !fixed[FES_IP_R0];
    if (a->r0_tie)
        p->R0 = p->Km + FES_R0_KM_OFFSET;
    return 0;
}

static int parse_args(int argc, char **argv, dargs *a)
{
    const char *cmd = "design";
    static const struct option longopts[] = {{"model", required_argument, NULL, 'm'},
                                             {"budget", required_argument, NULL, 'b'},
                                             {"free", required_argument, NULL, 'F'},
                                             {"fix", required_argument, NULL, 'X'},
                                             {"r0-tie", no_argument, NULL, 'T'},
                                             {"noise", required_argument, NULL, 'n'},
                                             {"rest", required_argument, NULL, 'r'},
                                             {"ipi-min", required_argument, NULL, 'i'},
                                             {"doublets", required_argument, NULL, 'd'},
                                             {"force-max", required_argument, NULL, 'f'},
                                             {"fatigue-max", required_argument, NULL, 'g'},
                                             {"given", required_argument, NULL, 'G'},
                                             {"compare", required_argument, NULL, 'c'},
                                             {"json", required_argument, NULL, 'J'},
                                             {"out", required_argument, NULL, 'o'},
                                             {"plot", required_argument, NULL, 'P'},
                                             {"dt", required_argument, NULL, 't'},
                                             {"quiet", no_argument, NULL, 'q'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    cli_opts o = {.cmd = cmd, .shortopts = ":qh", .longopts = longopts, .repeatable = "c"};
    int c;
    optind = 1;
    while ((c = cli_getopt(&o, argc, argv)) != -1) {
        switch (c) {
        case 'm': a->model = optarg; break;
        case 'F': a->free_arg = optarg; break;
        case 'X': a->fix_arg = optarg; break;
        case 'T': a->r0_tie = 1; break;
        case 'G': a->given = optarg; break;
        case 'J': a->json = optarg; break;
        case 'o': a->out = optarg; break;
        case 'P': a->plot = optarg; break;
        case 'q': a->quiet = 1; break;
        case 'b':
            if (cli_double_min(cmd, "--budget", optarg, FES_DESIGN_DUR_LO_MS, 1, "ms",
                               &a->o.budget_ms) < 0)
                return FES_EXIT_USAGE;
            break;
        case 'n':
            if (cli_double_min(cmd, "--noise", optarg, 0, 0, "N", &a->o.noise_sd_n) < 0)
                return FES_EXIT_USAGE;
            break;
        case 'r':
            if (cli_double_min(cmd, "--rest", optarg, 0, 1, "ms", &a->o.rest_ms) < 0)
                return FES_EXIT_USAGE;
            break;
        case 'i':
            if (cli_double_min(cmd, "--ipi-min", optarg, 0, 0, "ms", &a->o.ipi_min_ms) < 0)
                return FES_EXIT_USAGE;
            if (a->o.ipi_min_ms > FES_DESIGN_IPI_HI_MS) {
                cli_msg(cmd, "--ipi-min: %s ms is above the candidates' longest interval (%g ms)",
                        optarg, FES_DESIGN_IPI_HI_MS);
                return FES_EXIT_USAGE;
            }
            break;
        case 'd':
            if (strcmp(optarg, "on") != 0 && strcmp(optarg, "off") != 0) {
                cli_msg(cmd, "--doublets: '%s' is not on or off", optarg);
                return FES_EXIT_USAGE;
            }
            a->o.doublets = strcmp(optarg, "on") == 0;
            break;
        case 'f':
            if (cli_double_min(cmd, "--force-max", optarg, 0, 0, "N", &a->o.force_max_n) < 0)
                return FES_EXIT_USAGE;
            break;
        case 'g':
            if (cli_double_min(cmd, "--fatigue-max", optarg, 0, 0, "", &a->o.fatigue_max) < 0)
                return FES_EXIT_USAGE;
            if (!(a->o.fatigue_max < 1)) {
                cli_msg(cmd, "--fatigue-max: %s must be a fraction below 1", optarg);
                return FES_EXIT_USAGE;
            }
            a->fatigue_given = 1;
            break;
        case 't':
            if (cli_double_min(cmd, "--dt", optarg, 0, 0, "ms", &a->dt) < 0)
                return FES_EXIT_USAGE;
            break;
        case 'c':
            if (a->ncompare == MAX_COMPARE) {
                cli_msg(cmd, "--compare: at most %d protocols", MAX_COMPARE);
                return FES_EXIT_USAGE;
            }
            a->compare[a->ncompare++] = optarg;
            break;
        case 'h': fputs(usage, stdout); return -1;
        default: return FES_EXIT_USAGE;
        }
    }
    if (!a->model || !(a->o.budget_ms > 0)) {
        cli_msg(cmd, "%s is required; see 'fes design --help'",
                !a->model ? "--model" : "--budget");
        return FES_EXIT_USAGE;
    }
    if (a->plot && !plot_kind(a->plot)) {
        cli_msg(cmd, "--plot: '%s' must end in .png or .svg", a->plot);
        return FES_EXIT_USAGE;
    }
    return 0;
}

static int check_files(const char *cmd, const dargs *a, char *plan_path, size_t n)
{
    cli_files in, outs;
    cli_files_init(&in);
    cli_files_init(&outs);
    cli_files_add_model(&in, "--model", a->model);
    for (size_t i = 0; i < a->ncompare; i++)
        cli_files_add_spec(&in, "--compare", a->compare[i]);
    cli_files_add(&outs, "--json", a->json);
    cli_files_add(&outs, "--plot", a->plot);
    if (a->out) {
        snprintf(plan_path, n, "%s/plan.json", a->out);
        /* a directory still to be made holds no input to clash with (and
         * cli_check_outputs resolves the directories of its paths) */
        struct stat st;
        if (stat(a->out, &st) == 0)
            cli_files_add(&outs, "--out", plan_path);
    }
    int rc = cli_check_outputs(cmd, &outs, &in);
    if (rc == 0 && a->json)
        rc = cli_probe_output(cmd, a->json);
    return rc;
}

static void print_plan(const fes_fim_setup *s, const dargs *a, const fes_design_result *r,
                       const fes_fim_stats *cmp, double cmp_ms, double cmp_peak, double secs)
{
    printf("plan: %zu trains, %.0f ms of train time (budget %.0f ms), noise %.3g N\n",
           r->ntrains, r->train_ms, a->o.budget_ms, a->o.noise_sd_n);
    printf("%3s  %-30s %9s %10s %10s\n", "#", "train", "train ms", "peak N", "adds D");
    for (size_t i = 0; i < r->ntrains; i++)
        printf("%3zu  %-30s %9.0f %10.1f %10.4f\n", i + 1, r->train[i].spec, r->train[i].dur_ms,
               r->train[i].peak_n, r->train[i].info_gain);
    if (s->model.has_fatigue)
        printf("predicted loss of A over the plan: %.1f %%\n", 100.0 * r->fatigue_loss);
    printf("\n%-10s %14s %14s %14s %9s\n", "parameter", "value", "se (plan)", "se (compare)",
           "ratio");
    for (size_t k = 0; k < s->nfree; k++)
        printf("%-10s %14.6g %14.4g %14.4g %9.3g\n", fes_fim_name(s, k), s->value[k],
               r->stats.se[k], cmp->se[k], r->stats.se[k] / cmp->se[k]);
    printf("%-10s %14s %14.5g %14.5g\n", "D", "", r->stats.d_criterion, cmp->d_criterion);
    printf("%-10s %14s %14.3g %14.3g\n", "cond", "", r->stats.cond, cmp->cond);
    printf("compare: ");
    for (size_t i = 0; i < a->ncompare; i++)
        printf("%s%s", i ? " + " : "", a->compare[i]);
    printf(" (%.0f ms of train time, peak %.1f N)\n", cmp_ms, cmp_peak);
    if (r->stats.singular)
        printf("warning: the plan's information is singular: some parameter is not "
               "determined by any train of the family\n");
    if (cmp->singular)
        printf("warning: the compared protocols' information is singular: they do not "
               "determine every free parameter\n");
    printf("searched %zu candidates, %zu simulations, in %.2f s\n", r->candidates,
           r->evaluations, secs);
}

/* DIR/plan.json: the schema fes record --plan reads. */
static int write_plan(const char *cmd, const dargs *a, const fes_design_result *r,
                      const char *path)
{
    if (cli_make_dirs(cmd, a->out, 1) < 0)
        return FES_EXIT_USAGE;
    json_t *trains = json_array(), *labels = json_array();
    for (size_t i = 0; i < r->ntrains; i++) {
        const fes_design_train *t = &r->train[i];
        char lab[160], w[32] = "";
        if (isfinite(t->width_us))
            snprintf(w, sizeof w, ", %.0f us", t->width_us);
        snprintf(lab, sizeof lab, "%s %.0f ms at %.4g Hz%s", t->doublet ? "VFT" : "CFT",
                 t->dur_ms, 1000.0 / t->ipi_ms, w);
        json_array_append_new(trains, json_string(t->spec));
        json_array_append_new(labels, json_string(lab));
    }
    json_t *root = json_pack("{s:o,s:o,s:I,s:f}", "trains", trains, "labels", labels, "fit",
                             (json_int_t)r->ntrains, "rest_ms", a->o.rest_ms);
    fes_error err;
    fes_error_clear(&err);
    int rc = root ? fes_json_write_file(root, path, &err) : FES_ENOMEM;
    json_decref(root);
    if (rc < 0) {
        if (root)
            cli_error(cmd, &err);
        else
            cli_msg(cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    return 0;
}

static int draw(const char *cmd, const dargs *a, const fes_design_result *r)
{
    char data[8192], body[1024];
    size_t at = (size_t)snprintf(data, sizeof data, "$info << EOD\n");
    for (size_t i = 0; i < r->ntrains && at < sizeof data; i++)
        at += (size_t)snprintf(data + at, sizeof data - at, "%zu \"%s\" %.9g\n", i + 1,
                               r->train[i].spec, r->train[i].info_gain);
    if (at < sizeof data)
        snprintf(data + at, sizeof data - at, "EOD\n");
    snprintf(body, sizeof body,
             "set title 'fes design: the information each train adds (D-criterion)'\n"
             "set ylabel 'D of the plan - D without the train'\n"
             "set style fill solid 0.6\nset boxwidth 0.6\nset xtics rotate by -30\n"
             "set yrange [0:*]\nunset key\n"
             "plot $info using 1:3:xtic(2) with boxes lc rgb '#3366aa'\n");
    return plot_file_report(cmd, "--plot", a->plot, 900, 500, data, body);
}

int cmd_design(int argc, char **argv)
{
    const char *cmd = "design";
    dargs a;
    memset(&a, 0, sizeof a);
    a.free_arg = "4";
    fes_design_options_init(&a.o);
    int rc = parse_args(argc, argv, &a);
    if (rc != 0)
        return rc < 0 ? FES_EXIT_OK : rc;
    char plan_path[8200] = "";
    if ((rc = check_files(cmd, &a, plan_path, sizeof plan_path)) != 0)
        return rc;
    fes_params p;
    if ((rc = cli_load_model(cmd, a.model, &p)) != 0)
        return rc;
    if (a.ncompare == 0)
        a.compare[a.ncompare++] = p.has_width ? PAPER_PROTOCOL_W : PAPER_PROTOCOL;
    if (a.fatigue_given && !p.has_fatigue) {
        cli_msg(cmd, "--fatigue-max: the model has no fatigue block (give --model with one)");
        return FES_EXIT_USAGE;
    }
    int which[FES_IP_COUNT];
    size_t nfree;
    if (parse_params(cmd, &a, &p, which, &nfree) < 0)
        return FES_EXIT_USAGE;
    fes_error err;
    fes_error_clear(&err);
    if (fes_params_validate(&p, &err) < 0) {
        cli_msg(cmd, "--fix: %s", err.msg);
        return FES_EXIT_USAGE;
    }
    fes_fim_setup s;
    if (fes_fim_setup_init(&s, &p, which, nfree, a.r0_tie, a.dt, &err) < 0) {
        cli_msg(cmd, "--free: %s", err.msg);
        return FES_EXIT_USAGE;
    }
    double t0 = cli_now_s();
    design_given g;
    memset(&g, 0, sizeof g);
    double Mg[FES_IP_COUNT * FES_IP_COUNT];
    memset(Mg, 0, sizeof Mg);
    fes_design_result r;
    memset(&r, 0, sizeof r);
    json_t *root = NULL, *cmpj = NULL;
    if (a.given) {
        fes_params fitted;
        if ((rc = design_given_load(cmd, a.given, &g)) != 0 ||
            (rc = design_given_fit(cmd, &g, &p, which, nfree, a.r0_tie, &fitted)) != 0)
            goto out;
        if (fes_fim_setup_init(&s, &fitted, which, nfree, a.r0_tie, a.dt, &err) < 0) {
            cli_msg(cmd, "--given: at the fit, %s", err.msg);
            rc = FES_EXIT_USAGE;
            goto out;
        }
        if ((rc = design_given_info(cmd, &g, &s, Mg)) != 0)
            goto out;
        if (!a.quiet) {
            printf("given: %zu recordings of %s, fitted (RMS residual %.3g N):", g.n, a.given,
                   g.rms_n);
            for (size_t k = 0; k < nfree; k++)
                printf(" %s %.5g", fes_fim_name(&s, k), s.value[k]);
            printf("\n");
        }
    }
    /* the compared protocols, each its own recording */
    double Mc[FES_IP_COUNT * FES_IP_COUNT], cmp_ms = 0.0, cmp_peak = 0.0;
    size_t bad_spec = 0;
    if ((rc = fes_design_specs_info(&s, a.compare, a.ncompare, fes_pulses_read, NULL, Mc,
                                    &cmp_peak, &cmp_ms, &bad_spec, &err)) < 0) {
        if (err.source[0])
            cli_msg(cmd, "--compare '%s': %s: %s", a.compare[bad_spec], err.source, err.msg);
        else
            cli_msg(cmd, "--compare '%s': %s", a.compare[bad_spec], err.msg);
        rc = cli_exit_code(rc);
        goto out;
    }
    for (size_t k = 0; k < nfree * nfree; k++)
        Mc[k] += Mg[k];
    fes_fim_stats cst;
    if ((rc = fes_fim_stats_compute(&s, Mc, a.o.noise_sd_n, &cst, &err)) < 0 ||
        (rc = fes_design_run(&s, &a.o, a.given ? Mg : NULL, &r, &err)) < 0) {
        cli_msg(cmd, "%s", err.msg);
        rc = cli_exit_code(rc);
        goto out;
    }
    double secs = cli_now_s() - t0;
    if (!a.quiet)
        print_plan(&s, &a, &r, &cst, cmp_ms, cmp_peak, secs);
    if (r.stats.singular || cst.singular)
        cli_msg(cmd, "warning: the %s information is singular (d_criterion null)",
                r.stats.singular ? "plan's" : "compared protocols'");
    if (a.json) {
        cmpj = json_object();
        json_t *ct = json_array();
        for (size_t i = 0; cmpj && ct && i < a.ncompare; i++)
            json_array_append_new(ct, json_string(a.compare[i]));
        if (!cmpj || !ct || json_object_set_new(cmpj, "trains", ct) < 0 ||
            fes_fim_stats_json(&s, &cst, cmpj) < 0 ||
            json_object_set_new(cmpj, "train_ms", json_real(cmp_ms)) < 0 ||
            !(root = fes_design_json(&s, &a.o, &r, cmpj))) {
            cmpj = NULL;
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto out;
        }
        cmpj = NULL;
        json_t *prov = cli_provenance();
        json_object_set_new(root, "provenance", prov ? prov : json_null());
        json_object_set_new(root, "seconds", json_real(secs));
        if (fes_json_write_file(root, a.json, &err) < 0) {
            cli_error(cmd, &err);
            rc = FES_EXIT_FAIL;
            goto out;
        }
    }
    if (a.out && (rc = write_plan(cmd, &a, &r, plan_path)) != 0)
        goto out;
    if (a.plot && (rc = draw(cmd, &a, &r)) != 0)
        goto out;
    rc = FES_EXIT_OK;
out:
    json_decref(root);
    json_decref(cmpj);
    fes_design_result_release(&r);
    design_given_release(&g);
    return rc;
}
