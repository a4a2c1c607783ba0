"""A stand-in child process for the supervisor tests.

Prints a few lines (stdout and stderr), optionally joins a swarm and declares a
liveliness token as NAME, optionally starts a grandchild, exits after a while or
on SIGTERM (closing its session), or ignores SIGTERM."""

import argparse
import os
import signal
import subprocess
import sys
import time

p = argparse.ArgumentParser()
p.add_argument("--name", required=True)
p.add_argument("--swarm-id", default="")
p.add_argument("--connect", default="")
p.add_argument("--incarnation", type=int, default=0)
p.add_argument("--body", default="")
p.add_argument("--controller", default="")
p.add_argument("--exit-after", type=float, default=0.0)
p.add_argument("--code", type=int, default=0)
p.add_argument("--ignore-term", action="store_true")
p.add_argument("--grandchild", action="store_true")
a = p.parse_args()

stop = False


def on_term(signum, frame):
    global stop
    stop = True


signal.signal(signal.SIGTERM, signal.SIG_IGN if a.ignore_term else on_term)
print(f"hello from {a.name} incarnation {a.incarnation} body={a.body} controller={a.controller} pid={os.getpid()}", flush=True)
print("a line on stderr", file=sys.stderr, flush=True)
if a.grandchild:
    g = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    print(f"grandchild {g.pid}", flush=True)

session = token = None
if a.swarm_id:
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    conf.insert_json5("connect/endpoints", f'["{a.connect}"]')
    session = zenoh.open(conf)
    token = session.liveliness().declare_token(f"swarm/{a.swarm_id}/alive/{a.name}")
try:
    t0 = time.monotonic()
    while not stop:
        if a.exit_after and time.monotonic() - t0 > a.exit_after:
            print(f"exiting with {a.code}", flush=True)
            break
        time.sleep(0.02)
finally:
    if session is not None:
        token.undeclare()
        session.close()
sys.exit(a.code)
