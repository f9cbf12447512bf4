/*
 * textfile.c - whole text files into memory, for the CSV and JSON
 * readers: stdin as "-"; directories, FIFOs, devices, binary data and huge
 * files refused with a message naming the file.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fes_internal.h"
#include "io_internal.h"

size_t fes_nul_line(const char *text, size_t len)
{
    const char *nul = memchr(text, '\0', len);
    if (!nul)
        return 0;
    /* Lines end as in fes_csv_parse's loop: LF, CRLF or a lone CR. p[1]
     * exists, since p < nul. */
    size_t line = 1;
    for (const char *p = text; p < nul; p++)
        line += *p == '\n' || (*p == '\r' && p[1] != '\n');
    return line;
}

int fes_read_all(const char *path, char **buf_out, size_t *len_out, fes_error *err)
{
    FILE *f = stdin;
    if (strcmp(path, "-") != 0) {
        /* Non-blocking, so that opening a FIFO does not wait for a writer;
         * only a regular file is read (a FIFO or a device would block or
         * never end: /dev/zero, /dev/urandom, a terminal). */
        int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
        if (fd < 0)
            return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot open: %s",
                                 strerror(errno));
        struct stat st;
        const char *kind = NULL;
        if (fstat(fd, &st) != 0)
            kind = "cannot be examined";
        else if (S_ISDIR(st.st_mode))
            kind = "is a directory";
        else if (S_ISFIFO(st.st_mode))
            kind = "is not a regular file (a FIFO): give a file, or - for standard input";
        else if (S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode))
            kind = "is not a regular file (a device): give a file, or - for standard input";
        else if (!S_ISREG(st.st_mode))
            kind = "is not a regular file: give a file, or - for standard input";
        int flags = kind ? 0 : fcntl(fd, F_GETFL);
        if (!kind && (flags < 0 || fcntl(fd, F_SETFL, flags & ~O_NONBLOCK) < 0))
            kind = "cannot be read";
        if (!kind && !(f = fdopen(fd, "rb")))
            kind = "cannot be read";
        if (kind) {
            close(fd);
            return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "%s", kind);
        }
    }
    size_t cap = 1 << 16, len = 0;
    char *buf = fes_malloc(cap + 1);
    int rc = FES_OK;
    if (!buf) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), path, 0, "out of memory");
        goto out;
    }
    for (;;) {
        if (len == cap) {
            if (cap >= MAX_FILE_BYTES) {
                rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, 0,
                                   "file larger than %zu bytes", MAX_FILE_BYTES);
                goto out;
            }
            size_t ncap = cap * 2;
            char *nb = fes_realloc(buf, ncap + 1);
            if (!nb) {
                rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), path, 0, "out of memory");
                goto out;
            }
            buf = nb;
            cap = ncap;
        }
        size_t got = fread(buf + len, 1, cap - len, f);
        /* No text file holds a NUL byte: stop at the first one instead of
         * reading on (--data /dev/zero took 1 GB before being refused). */
        if (got && memchr(buf + len, '\0', got)) {
            len += got;
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), path, fes_nul_line(buf, len),
                               "binary data (a NUL byte): not a text file");
            goto out;
        }
        len += got;
        if (got == 0) {
            if (ferror(f))
                rc = fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "read error: %s",
                                   strerror(errno));
            break;
        }
    }
out:
    if (f != stdin)
        fclose(f);
    if (rc < 0) {
        fes_free(buf);
        return rc;
    }
    buf[len] = '\0';
    *buf_out = buf;
    *len_out = len;
    return FES_OK;
}
