"""One command framework (issue 28): every verb is declared by its own module (its arguments
and its run function), deploy/cli.py keeps the top-level parser and one error mapping, and
every verb answers --help with its own usage."""

from __future__ import annotations

import ast
import importlib
import inspect
from pathlib import Path

import pytest

from deploy import cli

MAX_LINES = 80


@pytest.mark.parametrize("verb", sorted(cli.VERBS))
def test_every_verb_answers_help_with_its_own_usage(verb, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main([verb, "--help"])
    out = capsys.readouterr().out
    assert e.value.code == 0 and out.startswith(f"usage: swarm {verb} "), out


@pytest.mark.parametrize("verb", sorted(cli.VERBS))
def test_every_verb_is_declared_by_its_module_with_its_run_function(verb):
    module = importlib.import_module(f"deploy.{cli.VERBS[verb][0]}")
    parser = cli._parser(verb)
    assert verb in module.VERBS and callable(parser.verbs[verb].get_default("func"))
    assert [v for v, sp in parser.verbs.items() if sp.get_default("func")] == [verb]  # the others only listed


# being rewritten in its own change (issue 28: simulate driving the monitor's fault plan)
LONG_FOR_NOW = {("sim.py", "simulate")}


def test_no_function_of_deploy_is_over_80_lines():
    deploy = Path(cli.__file__).parent
    long = []
    for path in sorted(deploy.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > MAX_LINES:
                if (path.name, node.name) not in LONG_FOR_NOW:
                    long.append((path.name, node.name, node.end_lineno - node.lineno + 1))
    for verb, (module, _) in cli.VERBS.items():  # each verb's declaration and run function (lambdas included)
        run = cli._parser(verb).verbs[verb].get_default("func")
        for fn in (importlib.import_module(f"deploy.{module}").VERBS[verb], run):
            n = len(inspect.getsourcelines(fn)[0])
            if n > MAX_LINES:
                long.append((module, fn.__name__, n))
    assert not long, long


def test_ctrl_c_in_a_verb_the_monitor_parses_exits_130(monkeypatch):
    import monitor

    def interrupted(argv):
        raise KeyboardInterrupt

    monkeypatch.setattr(monitor, "trace_main", interrupted)
    assert cli.main(["trace", "t.rec"]) == 130


def test_a_handed_over_verb_gets_its_arguments_untouched(monkeypatch):
    import monitor

    seen = []
    monkeypatch.setattr(monitor, "trace_main", lambda argv: seen.append(argv) or 0)
    argv = ["t.rec", "--json", "-5", "--", "-h", "--tail=3"]
    assert cli.main(["trace", *argv]) == 0 and seen == [argv]


def test_a_verb_that_is_not_the_first_argument_still_gets_its_own_arguments(capsys):
    # only the first argument's verb is built at once: a verb after a stray flag is built on a second pass
    with pytest.raises(SystemExit) as e:
        cli.main(["-x", "up"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "swarm up: error: the following arguments are required: scenario" in err, err
