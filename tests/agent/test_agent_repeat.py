"""A real robot process, driven by hand over a hub: Sensors for a tick it already answered
(what a world resumed from its checkpoint sends) get the same command again, without the
brain running a second time for that tick."""

import signal

import pytest

import swarm_bus
from swarm_bus import Activity, Command, Sensors, keys
from tests.agent.test_agent_e2e import scenario
from tests.helpers import wait_until

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_repeated_sensors_tick_gets_the_last_command_again(spawn, tmp_path, port, swarm_id, mode):
    sc = scenario("a-cmommt").with_overrides(**{"alliance.sensor_timeout": 0.0, "mode": mode})
    path = tmp_path / "s.json"
    swarm_bus.dump_scenario(sc, path)
    endpoint = f"tcp/127.0.0.1:{port}"
    cmds: list[Command] = []
    acts: list[Activity] = []
    alive: list[tuple[str, bool]] = []
    with swarm_bus.open_bus(swarm_bus.SessionOptions(listen=[endpoint]), swarm_id, "world") as hub:
        hub.subscribe(keys.all_commands(swarm_id), lambda m, k: cmds.append(m), expect=Command)
        hub.subscribe(keys.all_activity(swarm_id), lambda m, k: acts.append(m), expect=Activity)
        hub.watch_alive(lambda name, up: alive.append((name, up)), role="robot")
        p = spawn("robot_agent", "--id", "r0", "--scenario", str(path), "--swarm-id", swarm_id, "--connect", endpoint)
        wait_until(lambda: ("robot/r0", True) in alive, timeout=15, what="robot token")

        def sensors(tick, targets):
            hub.publish(keys.sensors(swarm_id, "r0"), Sensors(robot="r0", tick=tick, time=tick * sc.tick_seconds,
                                                             pose=[0.0, 0.0, 0.0], sensing_range=1000.0,
                                                             targets=targets))

        sensors(1, [])
        wait_until(lambda: len(cmds) == 1, timeout=10, what="the command of tick 1")
        first = cmds[0]
        n_acts = len(acts)
        # tick 1 again, now with a target in view: a brain run would turn towards it
        sensors(1, [[0.0, 600.0]])
        wait_until(lambda: len(cmds) == 2, timeout=10, what="the command of tick 1 again")
        again = cmds[1]
        assert again.tick == 1 and (again.speed, again.turn_rate) == (first.speed, first.turn_rate)
        assert again.seq > first.seq  # published anew, not a stale sample
        # the next tick runs the brain again, which does track the target
        sensors(2, [[0.0, 600.0]])
        wait_until(lambda: len(cmds) == 3, timeout=10, what="the command of tick 2")
        assert cmds[2].tick == 2 and cmds[2].turn_rate > 0 and cmds[2].turn_rate != first.turn_rate
        assert not any(a.tick == 1 for a in acts[n_acts:])  # no second broadcast of tick 1
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=10) == 0, spawn.log(p)
    assert "sensors of tick 1 again" in spawn.log(p)
