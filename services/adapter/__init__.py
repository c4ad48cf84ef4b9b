"""The adapter stage: one interface instance's raw samples in, measured actions out.

- :mod:`.core`: :class:`~.core.AdapterCore`, the interface's discretiser with its clock ticks (pure);
- :mod:`.synthetic`: the synthetic participant as a raw-sample source (pure);
- :mod:`.config`: ``[services.<adapter>]`` and the table of each source kind;
- :mod:`.factory`: the core and the synthetic participant built from the config;
- :mod:`.sources`: one :class:`~.sources.Source` per input kind (synthetic, device, replay, keyboard, bus);
- :mod:`.service`: the service shell (``teleassist run adapter``).
"""
