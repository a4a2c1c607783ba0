"""A robot driver for alliance-swarm whose "hardware" is a Clearpath Husky simulated by PyBullet.

`husky-driver --robot r0 --swarm-id S [session flags]` (or `python -m husky_driver`) keeps
the driver contract of alliance-swarm's docs/porting.md: it turns the agent's commands
into the Husky's wheel speeds within the Husky's own speed and acceleration limits, steps
PyBullet's physics in real time, and publishes the wheels' odometry as the robot's sensors.
"""

__version__ = "0.1.0"
