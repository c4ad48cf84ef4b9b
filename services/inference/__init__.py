"""The inference stage: the participant's model and an inference result for every measured command.

- :mod:`.core`: :class:`~.core.InferenceCore` (pure); :mod:`.config`: ``[services.inference]``;
- :mod:`.factory`: the core with the participant's current model from the store;
- :mod:`.service`: the service shell (``teleassist run inference``).
"""
