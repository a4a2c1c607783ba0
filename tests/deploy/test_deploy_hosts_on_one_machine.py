"""The shipped cmommt-hosts on one machine (issue 26): without --connect, `swarm up` ignores
its [hosts] placement (docs/usage.md, "From one host to several"), so the local supervisor
carries out every fault, and the lockstep run replays `swarm sim` exactly."""

from __future__ import annotations

import json

import pytest

from deploy import _scenarios
from deploy.sim import simulate
from swarm_bus import load_scenario
from tests.helpers import run_swarm_up

pytestmark = pytest.mark.integration


@pytest.mark.slow
def test_cmommt_hosts_on_one_machine_is_swarm_sims_run(tmp_path):
    out = tmp_path / "run"
    code, text = run_swarm_up("cmommt-hosts", "--out", str(out), timeout=600)
    rep = json.loads((out / "report.json").read_text())
    assert code == 0 and rep["outcome"] == "ok", (rep.get("problems"), text[-3000:])
    done = {(f["kind"], f["target"]): f["result"] for f in rep["faults"]}
    assert done == {("kill", "a1"): "ok", ("partition", ""): "ok", ("heal", "fault2"): "ok", ("restart", "a1"): "ok",
                    ("kill", "b2"): "ok", ("restart", "b2"): "ok"}, rep["faults"]
    assert not load_scenario(out / "scenario.json").hosts  # what every process read: nothing placed elsewhere
    assert rep["launcher"]["placed_elsewhere"] == []
    assert rep["cmommt"]["A"] == pytest.approx(simulate(_scenarios.resolve("cmommt-hosts")).score["A"], abs=1e-12)
