"""The live pipeline's functional core: adapter, synthetic user, inference, policy and simulator, without any I/O.

Each service in ``services/`` is a thin shell around one of these cores, and
:mod:`teleassist.pipeline.session` composes the same cores in one process,
so a seeded lock-step session gives the same trial outcomes live and
in-process.

- :mod:`~teleassist.pipeline.adapter`: raw samples → measured actions;
- :mod:`~teleassist.pipeline.user`: the synthetic user as an input source;
- :mod:`~teleassist.pipeline.inference`: measured actions + robot state + model → inference results;
- :mod:`~teleassist.pipeline.policy`: measured actions + inference → decisions and commands;
- :mod:`~teleassist.pipeline.simulator`: commands → the robot, the trial lifecycle;
- :mod:`~teleassist.pipeline.schedule`, :mod:`~teleassist.pipeline.config`, :mod:`~teleassist.pipeline.parts`.
"""
