"""The policy stage: an assistance plugin with ε; exactly one command (and its decision) per measured action.

- :mod:`.core`: :class:`~.core.PolicyCore` (pure); :mod:`.config`: ``[services.policy]``;
- :mod:`.factory`: the core for the served interface; :mod:`.service`: the service shell (``teleassist run policy``).
"""
