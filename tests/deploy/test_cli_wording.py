"""What the CLI says to a user (issue 30): each verb's own usage on a bad flag, the top-level
help naming every train method, swarm sim taking up's --scale and --time-mode (realtime
refused with its reason), sim's advice on a used --out, and compose's build context."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deploy._compose import REPO
from deploy.cli import main

# every verb, with the arguments it needs before a bad flag is the only thing wrong
VERBS = {"up": ["cmommt-paper"], "config": ["cmommt-paper"], "ps": [], "logs": ["RUN"], "down": ["RUN"], "demo": [],
         "sim": ["cmommt-paper"], "sweep": ["grid.toml"], "figures": [], "compose": ["cmommt-paper"], "router": [],
         "credentials": ["cmommt-paper", "--swarm-id", "x", "--out", "d"], "schema": [], "trace": ["t.rec"],
         "fault": ["--swarm-id", "x", "kill", "r0"], "report": ["RUN"], "check-driver": ["--robot", "r0"],
         "ros2-bridge": ["--robot", "r0", "--namespace", "/r0"], "plot": ["RUN"], "replay-robot": ["RUN", "--robot", "r0"],
         "live": ["--swarm-id", "x"], "train": ["lazyq", "--out", "p.npz"], "node": ["cmommt-hosts", "--host", "lab-a",
         "--connect", "tcp/127.0.0.1:1"], "health": ["world", "--swarm-id", "x"]}


def test_the_verb_table_covers_every_verb():
    from deploy.cli import _parser

    assert set(VERBS) == set(_parser().verbs), set(_parser().verbs) ^ set(VERBS)


@pytest.mark.parametrize("verb", sorted(VERBS))
def test_a_bad_flag_prints_the_verbs_own_usage(verb, capsys):
    with pytest.raises(SystemExit) as e:
        main([verb, *VERBS[verb], "--bogus"])
    err = capsys.readouterr().err
    shown = "swarm train lazyq" if verb == "train" else f"swarm {verb}"
    assert e.value.code == 2 and err.startswith(f"usage: {shown} "), err
    assert "--bogus" in err and len(err.strip().splitlines()[-1]) < 200


def test_the_top_level_help_names_every_train_method(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    train = out.split("\n    train ", 1)[1].split("\n    node ", 1)[0]  # its line, and the wrapped rest
    assert "lazyq" in train and "vqql" in train and "forces" in train, out


def test_sim_takes_ups_scale_and_time_mode(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["sim", "cmommt-paper", "--scale", "r=3", "--ticks", "20", "--time-mode", "lockstep", "--out", str(out),
                 "--no-progress", "--set", "monitor.plots=false"]) == 0
    scenario = json.loads((out / "scenario.json").read_text())
    assert [g["count"] for g in scenario["robots"]] == [3] and scenario["mode"] == "lockstep", scenario["robots"]


def test_sim_refuses_realtime_in_one_line_and_starts_nothing(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["sim", "cmommt-paper", "--time-mode", "realtime", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "always lockstep" in err and "swarm up --time-mode realtime" in err, err
    assert not out.exists()


def test_sim_on_a_used_folder_does_not_advise_resume_which_it_refuses(tmp_path, capsys):
    out = tmp_path / "sim"
    small = ["--scale", "r=2", "--set", "monitor.plots=false"]  # the folder's verdict needs neither 10 robots nor plots
    assert main(["sim", "cmommt-paper", *small, "--ticks", "10", "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["sim", "cmommt-paper", *small, "--ticks", "10", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "--force" in err and "--resume" not in err, err
    assert main(["sim", "cmommt-paper", *small, "--ticks", "10", "--out", str(out), "--force", "--no-progress"]) == 0


def test_compose_hosts_outside_the_repository_says_its_build_context_is_this_machines(tmp_path, capsys):
    folder = tmp_path / "hosts"
    assert main(["compose", "cmommt-hosts", "--hosts", "-o", str(folder), "--insecure"]) == 0
    said = capsys.readouterr().out
    doc = json.loads((folder / "compose.lab-a.yaml").read_text())
    context = doc["services"]["node"]["build"]["context"]
    assert (folder / context).resolve() == REPO.resolve()  # it builds here
    assert "outside the repository" in said and "same folder of a clone" in said and context in said, said


def test_compose_hosts_inside_the_repository_builds_from_the_clone_with_no_note(tmp_path, capsys):
    folder = REPO / "runs" / f"compose-test-{tmp_path.name}"  # runs/ is git-ignored
    try:
        assert main(["compose", "cmommt-hosts", "--hosts", "-o", str(folder), "--insecure"]) == 0
        said = capsys.readouterr().out
        doc = json.loads((folder / "compose.lab-a.yaml").read_text())
        assert doc["services"]["node"]["build"]["context"] == "../.."  # the same in any clone
        assert "outside the repository" not in said, said
    finally:
        import shutil

        shutil.rmtree(folder, ignore_errors=True)
