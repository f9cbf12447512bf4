/*
 * plot.h - figures with gnuplot: a figure is a gnuplot script body (the
 * plot commands, reading CSV files by name); plot_figure saves it as
 * NAME.gp in the output directory, with the terminal settings for SVG and
 * PNG, and runs gnuplot on it to make NAME.svg and NAME.png. Users restyle
 * a figure by editing NAME.gp and running `gnuplot NAME.gp`.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_PLOT_H
#define FES_CLI_PLOT_H

#include <stddef.h>

/* 1 if a gnuplot with the svg and pngcairo (or png) terminals is on PATH. */
int plot_available(void);

/*
 * Write DIR/NAME.gp (working directory DIR: CSV names in `body` are
 * relative to it) and run it to produce DIR/NAME.svg and DIR/NAME.png, each
 * width x height pixels. `body` holds everything after the terminal and
 * output settings (set title/xlabel/ylabel/key..., plot ...). Returns 0, or
 * -1 with a message in why (size n) when gnuplot failed or is missing.
 */
int plot_figure(const char *dir, const char *name, int width, int height, const char *body,
                char *why, size_t n);

/*
 * The same in two halves, so that several gnuplots run side by side (and
 * beside the caller's own work): plot_start writes DIR/NAME.gp and starts
 * gnuplot on it without waiting, storing the child in *job; plot_finish
 * waits for that child. Each returns 0, or -1 with a message in why. Every
 * started job must be finished.
 */
typedef struct plot_job {
    long pid;        /* the gnuplot child, or -1 */
    char script[512];
} plot_job;

int plot_start(const char *dir, const char *name, int width, int height, const char *body,
               plot_job *job, char *why, size_t n);
int plot_finish(const char *dir, plot_job *job, char *why, size_t n);

/*
 * A pool of gnuplot processes, each drawing figures one after another
 * from their saved scripts (`load 'NAME.gp'` on its standard input). A
 * process pays gnuplot's start-up (loading cairo, pango and the fonts:
 * about 60 ms of CPU, more than drawing a small figure) once for all its
 * figures, and one process per core draws side by side with the caller.
 * The figures are the same, byte for byte, as `gnuplot NAME.gp` draws them:
 * each script starts with `reset` and sets its terminal and output.
 *
 * plot_pool_open starts the processes in DIR (the figures' directory) at
 * once, so that their start-up overlaps the caller's work; the first line
 * each sends back says whether it has the svg terminal. plot_pool_draw
 * writes DIR/NAME.gp and hands it to the process with the least work
 * waiting (cost: the caller's estimate of the figure's work, any unit).
 * plot_pool_finish waits for every figure; plot_pool_figure then says
 * whether one was drawn. plot_pool_free ends what is left (after a
 * failure: the processes are stopped) and frees the pool. None of them is
 * thread-safe: callers on several threads hold one lock around them.
 */
typedef struct plot_pool plot_pool;

/* Start n gnuplot processes (at least 1) working in dir; NULL if out of
 * memory. A process that cannot start is noticed later (plot_pool_available,
 * plot_pool_figure). */
plot_pool *plot_pool_open(const char *dir, size_t n);

/* 1 if gnuplot with the svg terminal is there (as plot_available), 0 if
 * not; waits for the processes' first line, once. */
int plot_pool_available(plot_pool *pp);

/* Write dir/NAME.gp (as plot_start) and queue it; 0, or -1 with a message
 * in why (size n) if the script cannot be written. Whether gnuplot drew it
 * is known after plot_pool_finish. */
int plot_pool_draw(plot_pool *pp, const char *name, int width, int height, const char *body,
                   double cost, char *why, size_t n);

/* Wait until every queued figure is drawn or failed and the processes have
 * exited. */
void plot_pool_finish(plot_pool *pp);

/* After plot_pool_finish: 0 if figure NAME was drawn, -1 with a message in
 * why if gnuplot failed on it (or it was never queued). */
int plot_pool_figure(const plot_pool *pp, const char *name, char *why, size_t n);

/* Stop the processes still running (a failed run does not wait for its
 * figures), reap them and free the pool; NULL is a no-op. */
void plot_pool_free(plot_pool *pp);

/*
 * One figure at a path the user named (--plot FILE.png|FILE.svg): the
 * format comes from the extension. plot_kind returns "png" or "svg" for a
 * path with that extension (any case), else NULL. plot_script_path puts
 * the script's name (FILE.gp beside FILE.png) into buf.
 */
const char *plot_kind(const char *path);
void plot_script_path(const char *path, char *buf, size_t n);

/*
 * Write FILE.gp (the data inline, so the script alone remakes the figure:
 * `gnuplot FILE.gp` in its directory) and run gnuplot on it to draw `path`
 * (width x height pixels). `data` holds gnuplot datablocks ($name << EOD
 * ... EOD) and `body` the plot commands after the terminal settings. The
 * figure appears only when complete (drawn under a temporary name, then
 * renamed). Returns 0 when drawn; 1 when no gnuplot is available (the
 * script is written: why says so); -1 with a message in why.
 */
int plot_file(const char *path, int width, int height, const char *data, const char *body,
              char *why, size_t n);

/*
 * plot_file for option `opt` of command cmd (e.g. "--plot"), saying what
 * happened: no gnuplot is a warning (the script is written), a failure an
 * error. Returns 0 (drawn, or the warning), or FES_EXIT_FAIL.
 */
int plot_file_report(const char *cmd, const char *opt, const char *path, int width, int height,
                     const char *data, const char *body);

#endif
