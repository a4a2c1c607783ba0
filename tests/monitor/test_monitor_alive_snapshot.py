"""The monitor's set of live processes changes on Zenoh's thread while its main thread
iterates it (which robots' final counters are still missing at the end). A liveliness
change in the middle of that iteration raised "Set changed size during iteration" and
would have failed a good run; the set is now replaced whole, never changed in place."""

from monitor._service import MonitorService
from swarm_bus import parse_scenario


class ChangesTheTeamWhenLookedAt(str):
    """A process name whose check (the iteration's startswith) runs the liveliness callback,
    as Zenoh's thread may between two steps of the main thread's loop."""

    def startswith(self, *args):
        self.service.note_alive("robot/r9", True)
        return str.startswith(self, *args)


def test_a_liveliness_change_during_the_end_of_run_check_is_no_crash(tmp_path):
    scn = parse_scenario({"name": "alive", "seed": 1, "ticks": 3, "robots": [{"name": "r", "count": 2}],
                          "monitor": {"plots": False}})
    svc = MonitorService(scn, "s1", tmp_path)
    name = ChangesTheTeamWhenLookedAt("robot/r0")
    name.service = svc
    svc.note_alive(name, True)
    svc.note_alive("world", True)
    assert svc._counters_missing() == ["robot/r0", "world"]  # the snapshot it began with
    assert "robot/r9" in svc.alive
    svc.note_alive("world", False)
    assert "world" not in svc.alive and "robot/r0" in svc.alive
