"""The monitor reads the run's topology from run.json (which `swarm up` writes) to say why a
router fault cannot be carried out; a folder with no launcher's run.json has none."""

import json

from monitor._faults import launcher_topology


def test_the_topology_is_read_from_run_json(tmp_path):
    (tmp_path / "run.json").write_text(json.dumps({"topology": "star (hub is a router)"}))
    assert launcher_topology(tmp_path) == "star (hub is a router)"


def test_no_run_json_a_torn_one_or_a_strange_value_give_none(tmp_path):
    assert launcher_topology(tmp_path) == ""
    (tmp_path / "run.json").write_text('{"topology": ')
    assert launcher_topology(tmp_path) == ""
    (tmp_path / "run.json").write_text(json.dumps({"topology": ["mesh"]}))
    assert launcher_topology(tmp_path) == ""
    (tmp_path / "run.json").write_text(json.dumps(["not", "a", "dict"]))
    assert launcher_topology(tmp_path) == ""
