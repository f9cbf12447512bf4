"""Clients of fes's live view that never read (tests/cli/realtime_view_stuck.sh,
scripts/view_measure.sh): N connections to /events, each with a receive
buffer of 1 KiB, that send their request and then read nothing, until the
file QUIT appears or the view closes them.

usage: view_stuck.py VIEW_FILE N QUIT
"""
import os
import socket
import sys
import time
import urllib.parse

view_file, n, quit_file = sys.argv[1], int(sys.argv[2]), sys.argv[3]
for _ in range(400):
    if os.path.exists(view_file) and os.path.getsize(view_file) > 0:
        break
    time.sleep(0.025)
u = urllib.parse.urlsplit(open(view_file).read().strip())
socks = []
for _ in range(n):
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1024)
    s.connect((u.hostname, u.port))
    s.sendall(("GET /events?%s HTTP/1.1\r\nHost: %s:%d\r\n\r\n" % (u.query, u.hostname, u.port)).encode())
    socks.append(s)
print("stuck: %d clients on /events, reading nothing" % n, flush=True)
for _ in range(2400):
    if os.path.exists(quit_file):
        break
    time.sleep(0.025)
for s in socks:
    s.close()
