"""Interface-level intent inference: p(φi | the raw samples of a blow so far), with no task goal (issue 21).

After Loke and Argall (RSS 2025): a small recurrent network (or a logistic
baseline) trained on phase-2 calibration blows, where the prompted command is
the label, infers the intended interface command from the temporal pattern of
the raw signal. What a live service needs::

    model = IntentModel.load(path)          # or IntentStore(store).load(participant, interface)
    tracker = model.tracker()
    post = tracker.observe(sample, actions)  # per raw sample, with the discretiser's measured actions
    # or tracker.reset(event_id) at a blow's start, then tracker.step(sample) per sample of it

Modules: ``blows`` (segmenting and labelling), ``features`` (per-interface
extractors), ``logistic`` and ``gru`` (the two families; ``gru_train`` needs
PyTorch), ``model`` (the model and its tracker), ``storage`` (file and store),
``training`` and ``evaluation``.
"""

from teleassist.model.intent.model import IntentModel, IntentPosterior, IntentTracker
from teleassist.model.intent.storage import IntentStore, load_intent_model

__all__ = ["IntentModel", "IntentPosterior", "IntentStore", "IntentTracker", "load_intent_model"]
