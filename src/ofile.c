/*
 * ofile.c - output files that appear only when complete: written to a
 * temporary name in the same directory and renamed on success (see
 * fes/io.h).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <stdlib.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fes/io.h"
#include "fes_internal.h"

int fes_ofile_open(fes_ofile *o, const char *path, fes_error *err)
{
    memset(o, 0, sizeof *o);
    if (!path || !*path)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "empty output path");
    if (strcmp(path, "-") == 0) {
        o->fp = stdout;
        o->is_stdout = 1;
        return FES_OK;
    }
    if (strlen(path) >= sizeof o->path)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "output path too long");
    struct stat st;
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode))
        return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot write: is a directory");
    snprintf(o->path, sizeof o->path, "%s", path);
    if (stat(path, &st) == 0 && !S_ISREG(st.st_mode)) {
        /* A device or a FIFO (/dev/null, /dev/stdout, a pipe): write to it
         * directly; renaming a temporary file over it would replace the
         * device with a regular file. tmp stays empty: nothing to rename. */
        o->tmp[0] = '\0';
        o->fp = fopen(path, "w");
        if (!o->fp)
            return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot open: %s",
                                 strerror(errno));
        return FES_OK;
    }
    snprintf(o->tmp, sizeof o->tmp, "%s.tmp.XXXXXX", path);
    int fd = mkstemp(o->tmp);
    if (fd < 0) {
        int e = errno;
        o->tmp[0] = '\0';
        return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot create: %s", strerror(e));
    }
    /* mkstemp makes the file 0600; give it the permissions a plain fopen
     * would have (0666 minus the umask). */
    mode_t mask = umask(0);
    umask(mask);
    if (fchmod(fd, (mode_t)(0666 & ~mask)) != 0) {
        /* not fatal: the file stays private */
    }
    o->fp = fdopen(fd, "w");
    if (!o->fp) {
        int e = errno;
        close(fd);
        unlink(o->tmp);
        o->tmp[0] = '\0';
        return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot open: %s", strerror(e));
    }
    return FES_OK;
}

/* Flush and close o, its data still under the temporary name. On an error
 * the temporary file is removed. */
static int finish(fes_ofile *o, fes_error *err)
{
    if (!o->fp)
        return fes_error_set(err, FES_FAIL(FES_EIO), NULL, 0, "output not open");
    if (o->is_stdout) {
        int bad = fflush(stdout) != 0 || ferror(stdout);
        o->fp = NULL;
        return bad ? fes_error_set(err, FES_FAIL(FES_EIO), "stdout", 0, "write error") : FES_OK;
    }
    int bad = ferror(o->fp);
    int e = errno;
    if (fclose(o->fp) != 0 && !bad) {
        bad = 1;
        e = errno;
    }
    o->fp = NULL;
    if (bad) {
        if (o->tmp[0])
            unlink(o->tmp);
        o->tmp[0] = '\0';
        return fes_error_set(err, FES_FAIL(FES_EIO), o->path, 0, "write error: %s", strerror(e));
    }
    return FES_OK;
}

/* Rename a finished o into place. */
static int publish(fes_ofile *o, fes_error *err)
{
    if (!o->tmp[0])
        return FES_OK; /* stdout, or written in place (a device or FIFO) */
    if (rename(o->tmp, o->path) != 0) {
        int e = errno;
        unlink(o->tmp);
        o->tmp[0] = '\0';
        return fes_error_set(err, FES_FAIL(FES_EIO), o->path, 0, "cannot rename into place: %s",
                             strerror(e));
    }
    o->tmp[0] = '\0';
    return FES_OK;
}

int fes_ofile_commit(fes_ofile *o, fes_error *err)
{
    int rc = finish(o, err);
    return rc < 0 ? rc : publish(o, err);
}

int fes_ofile_commit_all(fes_ofile *const *files, size_t n, fes_error *err)
{
    /* Every file is finished before any is renamed: a write error on one
     * (a full disk, /dev/full) leaves none of them. */
    int rc = FES_OK;
    for (size_t i = 0; i < n; i++) {
        if (!files[i] || !files[i]->fp)
            continue;
        int r = finish(files[i], rc < 0 ? NULL : err);
        if (r < 0 && rc == FES_OK)
            rc = r;
    }
    if (rc < 0) {
        for (size_t i = 0; i < n; i++)
            if (files[i])
                fes_ofile_abort(files[i]);
        return rc;
    }
    for (size_t i = 0; i < n; i++) {
        if (!files[i])
            continue;
        int r = publish(files[i], rc < 0 ? NULL : err);
        if (r < 0 && rc == FES_OK)
            rc = r;
    }
    return rc;
}

void fes_ofile_abort(fes_ofile *o)
{
    if (o->fp && !o->is_stdout)
        fclose(o->fp);
    if (o->tmp[0])
        unlink(o->tmp);
    o->fp = NULL;
    o->tmp[0] = '\0';
}

