"""The simulator stage, the robot service: the robot plugin it hosts, its teleoperation layer, the trial schedule and the watchdog.

- :mod:`.core`: :class:`~.core.SimulatorCore` and :class:`~.core.Teleop` (pure); :mod:`.schedule`: the trials of a session;
- :mod:`.config`: ``[services.simulator]``; :mod:`.factory`: the core built from it;
- :mod:`.service`: the service shell, with the wall clock, lock-step frames and the watchdog (``teleassist run simulator``).
"""
