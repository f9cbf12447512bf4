/*
 * study_out.c - what the parts of `fes study` write with (study.h): the
 * report study.md, the values of study.json, the output files (each appears
 * only when complete) and the figures.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdarg.h>
#include <stdlib.h>
#include <time.h>

#include "cli.h"
#include "loop.h"
#include "plot.h"
#include "fes/io.h"
#include "study.h"

void study_md(study *s, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (n < 0)
        return;
    size_t need = s->md_len + (size_t)n + 1;
    if (need > s->md_cap) {
        size_t cap = need * 2;
        char *b = realloc(s->md, cap);
        if (!b) {
            s->md_oom = 1;
            return;
        }
        s->md = b;
        s->md_cap = cap;
    }
    va_start(ap, fmt);
    vsnprintf(s->md + s->md_len, (size_t)n + 1, fmt, ap);
    va_end(ap);
    s->md_len += (size_t)n;
}

const char *study_path(const study *s, const char *name)
{
    static char buf[4][4096];
    static int slot;
    slot = (slot + 1) % 4;
    snprintf(buf[slot], sizeof buf[slot], "%s/%s", s->o.out, name);
    return buf[slot];
}

/* An output file of DIR that appears only when complete. */
FILE *study_open(study *s, fes_ofile *of, const char *name)
{
    fes_error err;
    if (fes_ofile_open(of, study_path(s, name), &err) < 0) {
        cli_error(s->cmd, &err);
        return NULL;
    }
    return of->fp;
}

int study_close(study *s, fes_ofile *of)
{
    fes_error err;
    if (fes_ofile_commit(of, &err) < 0) {
        cli_error(s->cmd, &err);
        return -1;
    }
    return 0;
}

void study_figure(study *s, const char *name, int w, int h, const char *body)
{
    if (!s->plots) {
        /* still leave the script, so the figure can be made later */
        char why[256];
        if (plot_figure(s->o.out, name, w, h, body, why, sizeof why) < 0)
            s->plot_failed = 1;
        return;
    }
    char why[512];
    if (plot_figure(s->o.out, name, w, h, body, why, sizeof why) < 0) {
        cli_msg(s->cmd, "warning: figure %s: %s", name, why);
        s->plot_failed = 1;
    }
}

void study_loop_safe(const study *s, fes_control_options *o)
{
    fes_study_loop_safe(&s->plant, s->o.period_ms, s->o.width_us, o);
}

double study_hold(const study *s, fes_hold_options *ho)
{
    fes_hold_options_init(ho);
    ho->target_n = s->o.target_n;
    ho->band = 1e-2 * s->o.band_pct;
    ho->window_ms = s->o.window_ms;
    return fes_study_endurance_ms(1e3 * s->o.duration_s * s->o.scale, ho->window_ms);
}

void study_loop_paper(const study *s, fes_control_options *o)
{
    fes_study_loop_paper(&s->plant, s->o.period_ms, s->o.width_us, o);
}

json_t *study_loop_json(const fes_control_options *o)
{
    const fes_pid_options *p = &o->pid;
    return json_pack("{s:f,s:f,s:f,s:s,s:s,s:f,s:f,s:f}", "period_ms", o->period_ms,
                     "alpha_min", p->alpha_min, "alpha_max", p->alpha_max, "anti_windup",
                     cli_anti_windup_name((int)p->anti_windup), "derivative",
                     cli_derivative_name((int)p->derivative), "i_ident_ma", o->i_ident_ma,
                     "i_max_ma", o->i_max_ma, "pulse_width_us", o->pulse_width_us);
}


int study_write(study *s)
{
    if (s->md_oom) {
        cli_msg(s->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    fes_ofile om = {0};
    FILE *fm = study_open(s, &om, "study.md");
    if (!fm)
        return FES_EXIT_FAIL;
    fwrite(s->md, 1, s->md_len, fm);
    if (study_close(s, &om) < 0)
        return FES_EXIT_FAIL;
    fes_error err;
    if (fes_json_write_file(s->root, study_path(s, "study.json"), &err) < 0) {
        cli_error(s->cmd, &err);
        return FES_EXIT_FAIL;
    }
    return 0;
}

void study_begin(study *s)
{
    s->plots = plot_available();
    if (!s->plots)
        cli_msg(s->cmd, "warning: gnuplot (svg, pngcairo) not found: writing the .gp scripts only");
    s->root = json_object();
    json_t *prov = cli_provenance();
    if (prov)
        json_object_set_new(prov, "seed", json_integer((json_int_t)s->o.seed));
    json_object_set_new(s->root, "provenance", prov ? prov : json_null());
}
