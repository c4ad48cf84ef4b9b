"""teleassist's pipeline stages, one package each: a pure core, its config Struct, its factory and a thin service shell.

Each service is registered under the entry-point group ``teleassist.services``
and started with ``teleassist run SERVICE``; ``teleassist up`` supervises the
deployment's. The live pipeline:

- :mod:`~teleassist.services.adapter`: one interface instance, raw samples in, measured actions out;
- :mod:`~teleassist.services.inference`: the participant's model, an inference result per measured command;
- :mod:`~teleassist.services.policy`: an assistance plugin, one decision and one command per measured action;
- :mod:`~teleassist.services.simulator`: the point robot, the trial lifecycle, the watchdog;
- :mod:`~teleassist.services.logger`: every message into the lake;
- :mod:`~teleassist.services.study`: the browser app for a participant's session.

Shared by the stages: :mod:`~teleassist.services.interfaces` (the interface a stage
serves), :mod:`~teleassist.services.freshness` (the age rule for wall-clock input) and
:mod:`~teleassist.services.inprocess` (the four control stages' cores composed in one
process, to the same decisions as the live pipeline).
"""
