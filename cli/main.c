/*
 * main.c - the fes command: a table of subcommands (git style).
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "fes/io.h"

static int cmd_help(int argc, char **argv);

static const struct fes_cmd commands[] = {
    {"simulate", cmd_simulate, "integrate the muscle model for a stimulation train"},
    {"identify", cmd_identify, "fit model parameters to measured force with PSO"},
    {"validate", cmd_validate, "score a fitted model on other recordings"},
    {"tune", cmd_tune, "tune PID gains with PSO"},
    {"control", cmd_control, "run a closed-loop PID simulation"},
    {"paper", cmd_paper, "reproduce the paper end to end (report, figures)"},
    {"study", cmd_study, "fatigue, robustness and fatigue identification, in one seeded run"},
    {"run", cmd_run, "run the closed loop in real time against a plant process"},
    {"plant", cmd_plant, "serve the muscle model as a real-time device"},
    {"design", cmd_design, "propose the identification trains that determine a model best"},
    {"record", cmd_record, "record identification trains through a stimulator and a force sensor"},
    {"help", cmd_help, "show help for a command"},
};

static const size_t n_commands = sizeof commands / sizeof commands[0];

static const struct fes_cmd *find(const char *name)
{
    for (size_t i = 0; i < n_commands; i++)
        if (strcmp(commands[i].name, name) == 0)
            return &commands[i];
    return NULL;
}

static void usage(FILE *out)
{
    fprintf(out, "usage: fes <command> [options]\n       fes --version\n\ncommands:\n");
    for (size_t i = 0; i < n_commands; i++)
        fprintf(out, "  %-10s %s\n", commands[i].name, commands[i].summary);
    fprintf(out, "\n'fes help <command>' or 'fes <command> --help' shows a command's options.\n");
}

static int cmd_help(int argc, char **argv)
{
    if (argc < 2) {
        usage(stdout);
        return FES_EXIT_OK;
    }
    const struct fes_cmd *c = find(argv[1]);
    if (!c || c->run == cmd_help) {
        cli_msg("help", "unknown command '%s'", argv[1]);
        return FES_EXIT_USAGE;
    }
    char *args[] = {argv[1], "--help", NULL};
    return c->run(2, args);
}

int main(int argc, char **argv)
{
    fes_io_init();
    cli_set_argv(argc, argv);
    if (argc < 2) {
        usage(stderr);
        return FES_EXIT_USAGE;
    }
    if (strcmp(argv[1], "--version") == 0 || strcmp(argv[1], "version") == 0) {
        printf("fes %s\n", FES_VERSION);
        return FES_EXIT_OK;
    }
    if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0) {
        usage(stdout);
        return FES_EXIT_OK;
    }
    const struct fes_cmd *c = find(argv[1]);
    if (!c) {
        cli_msg(NULL, "'%s' is not a fes command; see 'fes --help'", argv[1]);
        return FES_EXIT_USAGE;
    }
    return c->run(argc - 1, argv + 1);
}
