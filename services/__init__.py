"""teleassist's services: thin shells that subscribe, decode, call the core and publish.

Each service is registered under the entry-point group ``teleassist.services``
and started with ``teleassist run SERVICE``; ``teleassist up`` supervises the
deployment's. The live pipeline:

- :mod:`~teleassist.services.adapter`: one interface instance, raw samples in, measured actions out;
- :mod:`~teleassist.services.inference`: the participant's model, an inference result per measured command;
- :mod:`~teleassist.services.policy`: an assistance plugin, one decision and one command per measured action;
- :mod:`~teleassist.services.simulator`: the point robot, the trial lifecycle, the watchdog.

Their cores are in :mod:`teleassist.pipeline`; :mod:`~teleassist.services.sources`
holds the adapter's threaded input sources.
"""
