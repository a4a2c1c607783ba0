"""The driver's stop rules on made-up timelines (no session): which command the body follows
as the agent's commands and liveliness token come and go."""

from swarm_bus import Command

from husky_driver.driver import Inbox

TIMEOUT = 0.5


def move(inbox: Inbox) -> None:
    inbox.on_command(Command(robot="r0", tick=1, speed=10.0, turn_rate=0.1), "k")


def test_it_follows_its_agent_until_the_command_is_stale():
    inbox = Inbox("r0")
    inbox.on_alive("robot/r0", True)
    move(inbox)
    at = inbox.command_at
    assert inbox.wanted(at + 0.4, TIMEOUT) == (10.0, 0.1)
    assert inbox.wanted(at + 0.6, TIMEOUT) == (0.0, 0.0)


def test_the_agents_token_loss_stops_it_at_once_and_a_late_command_does_not_restart_it():
    inbox = Inbox("r0")
    inbox.on_alive("robot/r0", True)
    move(inbox)
    at = inbox.command_at
    inbox.on_alive("robot/r1", False)  # another robot's agent: none of its business
    assert inbox.wanted(at, TIMEOUT) == (10.0, 0.1)
    inbox.on_alive("robot/r0", False)
    assert inbox.wanted(at, TIMEOUT) == (0.0, 0.0)
    move(inbox)  # it overtook the token's loss on the way
    inbox.on_alive("robot/r0", True)  # the next incarnation, which has commanded nothing yet
    assert inbox.wanted(at, TIMEOUT) == (0.0, 0.0)
    move(inbox)
    assert inbox.wanted(inbox.command_at, TIMEOUT) == (10.0, 0.1)


def test_no_command_is_obeyed_before_an_agent_is_there():
    inbox = Inbox("r0")
    move(inbox)
    inbox.on_alive("robot/r0", True)
    assert inbox.wanted(inbox.command_at, TIMEOUT) == (0.0, 0.0) and inbox.commands == 0


def test_ignoring_the_agent_the_last_command_holds_until_its_timeout():
    inbox = Inbox("r0", ignore_agent=True)
    inbox.on_alive("robot/r0", True)
    move(inbox)
    at = inbox.command_at
    inbox.on_alive("robot/r0", False)
    assert inbox.wanted(at + 0.4, TIMEOUT) == (10.0, 0.1)
    assert inbox.wanted(at + 0.6, TIMEOUT) == (0.0, 0.0)
