"""Runs the real launcher (deploy._up.Launcher) with the stand-ins of deploy_fake.py.

usage: deploy_run_fake.py SCENARIO OUT [--router] [--ROLE-args "ARGS"]..."""

import argparse
import shlex
import sys
from pathlib import Path

from deploy import _scenarios
from deploy._launch_plan import LaunchOptions
from deploy._up import Launcher

FAKE = str(Path(__file__).with_name("deploy_fake.py"))
p = argparse.ArgumentParser()
p.add_argument("scenario")
p.add_argument("out")
p.add_argument("--router", action="store_true")
p.add_argument("--ticks", type=int, default=None)
p.add_argument("--mesh-max", type=int, default=24)
p.add_argument("--mesh", action="store_true")
for role in ("world", "monitor", "robot"):
    p.add_argument(f"--{role}-args", default="")
a = p.parse_args()
sc = _scenarios.resolve(a.scenario, ticks=a.ticks)
programs = {role: [sys.executable, FAKE, "--role", role, *shlex.split(getattr(a, f"{role}_args"))]
            for role in ("world", "monitor", "robot")}
sys.exit(Launcher(sc, Path(a.out), LaunchOptions(router=a.router, progress=False, programs=programs, start_timeout=30,
                                                mesh_max_robots=a.mesh_max, mesh=a.mesh)).run())
