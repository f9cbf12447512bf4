/*
 * rt_link.c - the link to the peer (options, addresses, the token) and the
 * session's opening (hello, token, refusing intruders), for `fes run` and
 * `fes plant` (see rt.h; the protocol is docs/protocol.md).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include "fes/io.h"
#include "loop.h"
#include "rt.h"

/* How long each line of the opening may take, and a connect may retry. */
#define HANDSHAKE_NS 5000000000LL
#define CONNECT_WAIT_NS 10000000000LL

/* ====================================================================== */
/* Link options                                                           */
/* ====================================================================== */

const char rt_link_help[] =
    "  --listen ADDR:PORT  wait for the peer on a TCP address (PORT alone: loopback\n"
    "                    127.0.0.1; port 0 picks a free one), or --listen unix:PATH\n"
    "                    (a socket file only you can open). A non-loopback address\n"
    "                    is accepted with a warning: the token crosses the network\n"
    "                    in clear text\n"
    "  --connect ADDR:PORT|unix:PATH  connect to a peer that listens\n"
    "  --wait S          give up if no session opened within S seconds (default:\n"
    "                    10 s to connect; forever to listen)\n"
    "  --stdio           speak on standard input and output instead\n"
    "  --token T         the session token (8-128 of A-Z a-z 0-9 . _ ~ + / = : -);\n"
    "                    a socket needs one. T is visible to other users in ps:\n"
    "                    prefer --token-file\n"
    "  --token-file F    read the token from F, which must be yours and closed to\n"
    "                    group and others (chmod 600)\n"
    "  --speed N         run N times faster than real time (both sides must agree;\n"
    "                    default 1)\n"
    "  --ready-file F    once listening, write the address (with the port chosen)\n"
    "                    to F\n"
    "  --realtime        ask for SCHED_FIFO and locked memory (warns if refused)\n";

void rt_link_init(rt_link *l)
{
    memset(l, 0, sizeof *l);
    l->speed = 1.0;
    l->wait_s = (double)NAN;
    l->lfd = -1;
}

int rt_link_option(rt_link *l, const char *cmd, int c, const char *arg)
{
    switch (c) {
    case 'L': l->listen = arg; return 1;
    case 'C': l->connect = arg; return 1;
    case 'O': l->stdio = 1; return 1;
    case 'T': l->token_arg = arg; return 1;
    case 'F': l->token_file = arg; return 1;
    case 'Y': l->ready_file = arg; return 1;
    case 'Z': l->realtime = 1; return 1;
    case 'B':
        if (cli_double_min(cmd, "--wait", arg, 0, 0, "s", &l->wait_s) < 0)
            return -1;
        if (l->wait_s > 1e6) {
            cli_msg(cmd, "--wait: %s is above 1e6 s", arg);
            return -1;
        }
        return 1;
    case 'x':
        if (cli_double_min(cmd, "--speed", arg, 0, 0, "", &l->speed) < 0)
            return -1;
        if (l->speed > FES_PROTO_SPEED_MAX) {
            cli_msg(cmd, "--speed: %s is above %g", arg, FES_PROTO_SPEED_MAX);
            return -1;
        }
        return 1;
    default: return 0;
    }
}

static int is_loopback(const struct sockaddr_storage *a)
{
    if (a->ss_family == AF_INET) {
        const struct sockaddr_in *s = (const struct sockaddr_in *)(const void *)a;
        return (ntohl(s->sin_addr.s_addr) >> 24) == 127;
    }
    if (a->ss_family == AF_INET6) {
        const struct sockaddr_in6 *s = (const struct sockaddr_in6 *)(const void *)a;
        const unsigned char *b = s->sin6_addr.s6_addr;
        static const unsigned char lo[16] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1};
        static const unsigned char v4map[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0xff, 0xff};
        return memcmp(b, lo, 16) == 0 || (memcmp(b, v4map, 12) == 0 && b[12] == 127);
    }
    return a->ss_family == AF_UNIX;
}

/* The address in messages. */
static void describe(const struct sockaddr_storage *a, char *buf, size_t n)
{
    char host[INET6_ADDRSTRLEN] = "?";
    if (a->ss_family == AF_INET) {
        const struct sockaddr_in *s = (const struct sockaddr_in *)(const void *)a;
        inet_ntop(AF_INET, &s->sin_addr, host, sizeof host);
        snprintf(buf, n, "%s:%u", host, (unsigned)ntohs(s->sin_port));
    } else if (a->ss_family == AF_INET6) {
        const struct sockaddr_in6 *s = (const struct sockaddr_in6 *)(const void *)a;
        inet_ntop(AF_INET6, &s->sin6_addr, host, sizeof host);
        snprintf(buf, n, "[%s]:%u", host, (unsigned)ntohs(s->sin6_port));
    } else if (a->ss_family == AF_UNIX) {
        const struct sockaddr_un *s = (const struct sockaddr_un *)(const void *)a;
        snprintf(buf, n, "unix:%s", s->sun_path);
    } else {
        snprintf(buf, n, "?");
    }
}

/* ADDR:PORT, [V6]:PORT, PORT (loopback) or unix:PATH into l->addr. */
static int parse_address(rt_link *l, const char *cmd, const char *opt, const char *s, int listening)
{
    memset(&l->addr, 0, sizeof l->addr);
    if (strncmp(s, "unix:", 5) == 0) {
        struct sockaddr_un *u = (struct sockaddr_un *)(void *)&l->addr;
        size_t n = strlen(s + 5);
        if (n == 0 || n >= sizeof u->sun_path) {
            cli_msg(cmd, "%s: '%s': the socket path must have 1 to %zu characters", opt, s,
                    sizeof u->sun_path - 1);
            return -1;
        }
        u->sun_family = AF_UNIX;
        memcpy(u->sun_path, s + 5, n + 1);
        l->addr_len = (socklen_t)sizeof *u;
        l->kind = RT_UNIX;
        snprintf(l->where, sizeof l->where, "%s", s);
        return 0;
    }
    char host[128], port[16];
    const char *colon = strrchr(s, ':');
    if (!colon) {
        snprintf(host, sizeof host, "127.0.0.1");
        snprintf(port, sizeof port, "%s", s);
    } else {
        size_t hl = (size_t)(colon - s);
        if (hl >= 2 && s[0] == '[' && s[hl - 1] == ']') {
            s++;
            hl -= 2;
        }
        if (hl == 0 || hl >= sizeof host || strlen(colon + 1) >= sizeof port) {
            cli_msg(cmd, "%s: '%s' is not ADDR:PORT or unix:PATH", opt, s);
            return -1;
        }
        memcpy(host, s, hl);
        host[hl] = '\0';
        snprintf(port, sizeof port, "%s", colon + 1);
        if (strcmp(host, "localhost") == 0)
            snprintf(host, sizeof host, "127.0.0.1");
    }
    unsigned long long pv;
    if (cli_u64(cmd, opt, port, &pv) < 0)
        return -1;
    if (pv > 65535 || (pv == 0 && !listening)) {
        cli_msg(cmd, "%s: port %s is out of range [%d, 65535]", opt, port, listening ? 0 : 1);
        return -1;
    }
    /* Numeric addresses only: a name would depend on DNS, which decides
     * nothing about who may stimulate a person. */
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof hints);
    hints.ai_flags = AI_NUMERICHOST | AI_NUMERICSERV;
    hints.ai_socktype = SOCK_STREAM;
    if (getaddrinfo(host, port, &hints, &res) != 0 || !res) {
        cli_msg(cmd, "%s: '%s' is not a numeric address (e.g. 127.0.0.1 or [::1])", opt, host);
        return -1;
    }
    memcpy(&l->addr, res->ai_addr, res->ai_addrlen);
    l->addr_len = res->ai_addrlen;
    freeaddrinfo(res);
    l->kind = RT_TCP;
    describe(&l->addr, l->where, sizeof l->where);
    return 0;
}

static int load_token_file(rt_link *l, const char *cmd)
{
    const char *path = l->token_file;
    int fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) {
        cli_msg(cmd, "--token-file: cannot open '%s': %s", path, strerror(errno));
        return -1;
    }
    struct stat st;
    char buf[FES_PROTO_TOKEN_MAX + 8];
    ssize_t n = -1;
    int ok = 0;
    if (fstat(fd, &st) != 0)
        cli_msg(cmd, "--token-file: '%s': %s", path, strerror(errno));
    else if (!S_ISREG(st.st_mode))
        cli_msg(cmd, "--token-file: '%s' is not a regular file", path);
    else if (st.st_uid != geteuid())
        cli_msg(cmd, "--token-file: '%s' belongs to another user", path);
    else if (st.st_mode & (S_IRWXG | S_IRWXO))
        cli_msg(cmd, "--token-file: '%s' is open to group or others (mode %04o): chmod 600 it",
                path, (unsigned)(st.st_mode & 07777));
    else if ((n = read(fd, buf, sizeof buf - 1)) < 0)
        cli_msg(cmd, "--token-file: cannot read '%s': %s", path, strerror(errno));
    else
        ok = 1;
    close(fd);
    if (!ok)
        return -1;
    buf[n] = '\0';
    /* One line: a final newline (LF or CRLF) is not part of the token. */
    size_t len = (size_t)n;
    if (len > 0 && buf[len - 1] == '\n')
        buf[--len] = '\0';
    if (len > 0 && buf[len - 1] == '\r')
        buf[--len] = '\0';
    if (strlen(buf) != len || fes_proto_token_set(l->token, buf) < 0) {
        cli_msg(cmd,
                "--token-file: '%s' must hold one token of %u to %u characters of A-Z "
                "a-z 0-9 . _ ~ + / = : -",
                path, FES_PROTO_TOKEN_MIN, FES_PROTO_TOKEN_MAX);
        return -1;
    }
    return 0;
}

int rt_link_finish(rt_link *l, const char *cmd)
{
    int n = (l->listen != NULL) + (l->connect != NULL) + l->stdio;
    if (n != 1) {
        cli_msg(cmd, "%s; see 'fes %s --help'",
                n ? "give only one of --listen, --connect and --stdio"
                  : "--listen, --connect or --stdio is required",
                cmd);
        return FES_EXIT_USAGE;
    }
    if (l->token_arg && l->token_file) {
        cli_msg(cmd, "give --token or --token-file, not both");
        return FES_EXIT_USAGE;
    }
    if (l->token_arg && fes_proto_token_set(l->token, l->token_arg) < 0) {
        cli_msg(cmd, "--token: it must have %u to %u characters of A-Z a-z 0-9 . _ ~ + / = : -",
                FES_PROTO_TOKEN_MIN, FES_PROTO_TOKEN_MAX);
        return FES_EXIT_USAGE;
    }
    if (l->token_file && load_token_file(l, cmd) < 0)
        return FES_EXIT_USAGE;
    if (l->stdio) {
        l->kind = RT_STDIO;
        snprintf(l->where, sizeof l->where, "stdio");
        if (l->ready_file) {
            cli_msg(cmd, "--ready-file is for --listen");
            return FES_EXIT_USAGE;
        }
        return 0;
    }
    l->listening = l->listen != NULL;
    if (parse_address(l, cmd, l->listening ? "--listen" : "--connect",
                      l->listening ? l->listen : l->connect, l->listening) < 0)
        return FES_EXIT_USAGE;
    if (!l->listening && l->ready_file) {
        cli_msg(cmd, "--ready-file is for --listen");
        return FES_EXIT_USAGE;
    }
    if (!l->token[0]) {
        cli_msg(cmd, "a socket needs a session token: --token-file F (or --token T)");
        return FES_EXIT_USAGE;
    }
    if (!is_loopback(&l->addr))
        cli_msg(cmd,
                "warning: %s %s is NOT loopback: any machine that can reach it may try to "
                "connect, and the token crosses the network in clear text",
                l->listening ? "listening on" : "connecting to", l->where);
    return 0;
}

/* ====================================================================== */
/* Opening a session                                                      */
/* ====================================================================== */

static void nodelay(int fd)
{
    int one = 1;
    /* Lines are small and latency is the point: no Nagle batching. Fails
     * harmlessly on a Unix socket. */
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
}

static int open_listener(rt_link *l, const char *cmd)
{
    int fd = socket(l->addr.ss_family, SOCK_STREAM, 0);
    if (fd < 0) {
        cli_msg(cmd, "cannot create a socket: %s", strerror(errno));
        return -1;
    }
    fcntl(fd, F_SETFD, FD_CLOEXEC);
    int rc;
    if (l->kind == RT_UNIX) {
        const struct sockaddr_un *u = (const struct sockaddr_un *)(const void *)&l->addr;
        struct stat st;
        if (lstat(u->sun_path, &st) == 0) {
            /* A socket nobody answers on is left over from a crash: reuse
             * its name. Anything else is not ours to remove. */
            int probe = S_ISSOCK(st.st_mode) ? socket(AF_UNIX, SOCK_STREAM, 0) : -1;
            int stale = probe >= 0 &&
                        connect(probe, (const struct sockaddr *)&l->addr, l->addr_len) != 0 &&
                        errno == ECONNREFUSED;
            if (probe >= 0)
                close(probe);
            if (!stale) {
                cli_msg(cmd, "--listen: '%s' exists%s", u->sun_path,
                        S_ISSOCK(st.st_mode) ? " and a process listens on it" : "");
                close(fd);
                return -1;
            }
            unlink(u->sun_path);
        }
        /* Only the user may connect: the file is created 0600. */
        mode_t old = umask(077);
        rc = bind(fd, (const struct sockaddr *)&l->addr, l->addr_len);
        umask(old);
        if (rc == 0)
            l->unix_bound = 1;
    } else {
        int one = 1;
        setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
        rc = bind(fd, (const struct sockaddr *)&l->addr, l->addr_len);
    }
    if (rc != 0 || listen(fd, 8) != 0) {
        cli_msg(cmd, "--listen: cannot listen on %s: %s", l->where, strerror(errno));
        close(fd);
        return -1;
    }
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
    if (l->kind == RT_TCP) {
        l->addr_len = sizeof l->addr;
        getsockname(fd, (struct sockaddr *)&l->addr, &l->addr_len);
        describe(&l->addr, l->where, sizeof l->where);
    }
    l->lfd = fd;
    if (l->ready_file) {
        fes_ofile of;
        fes_error err;
        if (fes_ofile_open(&of, l->ready_file, &err) < 0 ||
            (fprintf(of.fp, "%s\n", l->where), fes_ofile_commit(&of, &err)) < 0) {
            cli_error(cmd, &err);
            return -1;
        }
    }
    cli_msg(cmd, "listening on %s", l->where);
    return 0;
}

/* Close a refused connection so that its peer still reads our reason: no
 * more output, discard what it sent (closing with unread input would reset
 * the connection and could destroy the reason before it is read). */
static void hang_up(int fd)
{
    shutdown(fd, SHUT_WR);
    char junk[512];
    struct pollfd p = {.fd = fd, .events = POLLIN};
    while (poll(&p, 1, 0) > 0 && read(fd, junk, sizeof junk) > 0) {
    }
    close(fd);
}

static void send_hello(rt_conn *c, const rt_link *l, fes_proto_role me)
{
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_HELLO;
    m.u.hello.version = FES_PROTO_VERSION;
    m.u.hello.role = me;
    memcpy(m.u.hello.token, l->token, sizeof m.u.hello.token);
    rt_conn_send(c, &m, 1000);
}

/* Read and check the peer's hello on c. 0 when it may go on; otherwise -1
 * with the reason in why. */
static int expect_hello(rt_conn *c, const rt_link *l, fes_proto_role peer, char *why, size_t n)
{
    fes_proto_msg m;
    fes_proto_error e;
    char lost[128];
    int rc = rt_conn_recv(c, &m, rt_now_ns() + HANDSHAKE_NS, &e);
    if (rc == 0) {
        snprintf(why, n, "no hello within %lld s", HANDSHAKE_NS / 1000000000LL);
        return -1;
    }
    if (rc < 0 && rc != FES_EPARSE) {
        snprintf(why, n, "%s before hello",
                 rt_signal_caught() ? "a signal" : rt_conn_lost(c, lost, sizeof lost));
        return -1;
    }
    if (rc == FES_EPARSE) {
        snprintf(why, n, "malformed hello: %s", e.msg);
        return -1;
    }
    if (m.kind == FES_PROTO_ERROR) {
        snprintf(why, n, "%s %.200s", m.u.error.code, m.u.error.text);
        return -1;
    }
    if (fes_proto_check_hello(&m, peer, l->token, &e) < 0) {
        snprintf(why, n, "%s", e.msg);
        return -1;
    }
    return 0;
}

/* Accept the next connection on l->lfd into *c: 0, -1 on a signal, -2
 * when the instant until_ns came first. */
static int accept_one(rt_link *l, rt_conn *c, char *peer, size_t n, int64_t until_ns)
{
    for (;;) {
        int f = rt_wait(-1, l->lfd, until_ns);
        if (f & RT_SIGNAL)
            return -1;
        if (!f)
            return -2;
        struct sockaddr_storage a;
        socklen_t al = sizeof a;
        int fd = accept(l->lfd, (struct sockaddr *)&a, &al);
        if (fd < 0)
            continue; /* EAGAIN: someone gave up; EINTR: look at the signal */
        fcntl(fd, F_SETFD, FD_CLOEXEC);
        nodelay(fd);
        if (l->kind == RT_UNIX)
            snprintf(peer, n, "%s", l->where);
        else
            describe(&a, peer, n);
        rt_conn_init(c, fd, fd, 1);
        return 0;
    }
}

/* connect(), bounded by the instant until_ns: an unreachable host would
 * otherwise hold a blocking connect for the kernel's two minutes of SYN
 * retries. 0, or -1 with errno. The socket is left blocking. */
static int try_connect(int fd, const rt_link *l, int64_t until_ns)
{
    int flags = fcntl(fd, F_GETFL);
    fcntl(fd, F_SETFL, flags | O_NONBLOCK);
    int rc = connect(fd, (const struct sockaddr *)&l->addr, l->addr_len);
    if (rc != 0 && errno == EINPROGRESS) {
        struct pollfd p = {.fd = fd, .events = POLLOUT};
        int64_t left = until_ns - rt_now_ns();
        int r = poll(&p, 1, left > 0 ? (int)(left / 1000000) + 1 : 0);
        int err = 0;
        socklen_t len = sizeof err;
        if (r == 0) {
            errno = ETIMEDOUT;
        } else if (r > 0 && getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len) == 0) {
            rc = err ? -1 : 0;
            errno = err;
        }
    }
    int saved = errno;
    fcntl(fd, F_SETFL, flags);
    errno = saved;
    return rc;
}

static int connect_peer(rt_link *l, const char *cmd, rt_conn *c)
{
    int64_t until = rt_now_ns() + (isnan(l->wait_s) ? CONNECT_WAIT_NS : (int64_t)(l->wait_s * 1e9));
    for (;;) {
        int fd = socket(l->addr.ss_family, SOCK_STREAM, 0);
        if (fd < 0) {
            cli_msg(cmd, "cannot create a socket: %s", strerror(errno));
            return FES_EXIT_FAIL;
        }
        fcntl(fd, F_SETFD, FD_CLOEXEC);
        if (try_connect(fd, l, until) == 0) {
            nodelay(fd);
            rt_conn_init(c, fd, fd, 1);
            return 0;
        }
        int e = errno;
        close(fd);
        /* Nobody listens yet: the peer may be starting. */
        int retry = e == ECONNREFUSED || e == ENOENT || e == EINTR;
        if (!retry || rt_now_ns() >= until || rt_signal_caught()) {
            cli_msg(cmd, "cannot connect to %s: %s", l->where,
                    rt_signal_caught() ? "interrupted" : strerror(e));
            return rt_signal_caught() ? 128 + rt_signal_caught() : FES_EXIT_USAGE;
        }
        rt_wait(-1, -1, rt_now_ns() + 50000000LL);
    }
}

int rt_link_open(rt_link *l, const char *cmd, fes_proto_role me, rt_conn *c)
{
    fes_proto_role peer = me == FES_PROTO_CONTROLLER ? FES_PROTO_PLANT : FES_PROTO_CONTROLLER;
    const char *peer_name = fes_proto_role_name((int)peer);
    char why[512];
    if (l->listening) {
        if (open_listener(l, cmd) < 0)
            return FES_EXIT_USAGE;
        int64_t until = isnan(l->wait_s) ? INT64_MAX : rt_now_ns() + (int64_t)(l->wait_s * 1e9);
        for (;;) {
            char from[160];
            int a = accept_one(l, c, from, sizeof from, until);
            if (a == -2) {
                cli_msg(cmd, "no %s opened a session within %g s (--wait)", peer_name, l->wait_s);
                return FES_EXIT_USAGE;
            }
            if (a < 0)
                return 128 + rt_signal_caught();
            if (expect_hello(c, l, peer, why, sizeof why) == 0) {
                send_hello(c, l, me);
                cli_msg(cmd, "%s connected from %s", peer_name, from);
                return 0;
            }
            /* Refused: the session has not started, nothing changed. */
            rt_conn_error(c, "refused", why);
            hang_up(c->rfd);
            c->rfd = c->wfd = -1;
            l->refused++;
            cli_msg(cmd, "refused a connection from %s: %s", from, why);
            if (rt_signal_caught())
                return 128 + rt_signal_caught();
        }
    }
    int rc;
    if (l->kind == RT_STDIO)
        rt_conn_init(c, STDIN_FILENO, STDOUT_FILENO, 0);
    else if ((rc = connect_peer(l, cmd, c)) != 0)
        return rc;
    /* The connecting side speaks first; on stdio the controller does. */
    int first = l->kind != RT_STDIO || me == FES_PROTO_CONTROLLER;
    if (first)
        send_hello(c, l, me);
    if (expect_hello(c, l, peer, why, sizeof why) < 0) {
        if (rt_signal_caught())
            return 128 + rt_signal_caught();
        if (!first)
            rt_conn_error(c, "refused", why);
        cli_msg(cmd, "the session with the %s on %s did not open: %s", peer_name, l->where, why);
        return FES_EXIT_USAGE;
    }
    if (!first)
        send_hello(c, l, me);
    return 0;
}

void rt_link_refuse(rt_link *l, const char *cmd)
{
    if (l->lfd < 0)
        return;
    for (;;) {
        struct sockaddr_storage a;
        socklen_t al = sizeof a;
        int fd = accept(l->lfd, (struct sockaddr *)&a, &al);
        if (fd < 0)
            return;
        char from[160];
        if (l->kind == RT_UNIX)
            snprintf(from, sizeof from, "%s", l->where);
        else
            describe(&a, from, sizeof from);
        rt_conn c;
        rt_conn_init(&c, fd, fd, 0);
        rt_conn_error(&c, "busy", "a session is running");
        hang_up(fd);
        l->refused++;
        cli_msg(cmd, "refused a connection from %s: a session is running", from);
    }
}

void rt_link_close(rt_link *l)
{
    if (l->lfd >= 0)
        close(l->lfd);
    l->lfd = -1;
    if (l->unix_bound) {
        unlink(((struct sockaddr_un *)(void *)&l->addr)->sun_path);
        l->unix_bound = 0;
    }
}
