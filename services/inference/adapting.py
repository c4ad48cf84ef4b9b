"""Online adaptation in the inference service: the known-goal results it published, joined with the policy's decisions on them.

The evidence for :class:`~teleassist.model.adaptation.Adapter` is the
known-goal posterior of each measured command, and it may only be used once
the decision on it is known: a corrected sample is never evidence (the
model's own correction would confirm itself). So every known-goal result is
kept until the decision that answers the same measured action arrives
(``decision/<name>``, joined on origin, blow and measured label), and the
pair goes to the adapter with the decision's outcome. A result whose decision
never comes is never evidence (it falls out of the bounded buffer).

When the model moved enough (:meth:`Adapter.should_announce`),
:meth:`OnlineAdaptation.on_decision` returns the adapted model: the service
stores it as a new version and announces it, so the lake, the results'
model ids and ``teleassist model diff`` show what moved and when. A frozen
adaptation (:class:`~teleassist.schemas.AdaptationControl` from the console)
keeps the model in use as it is.
"""

from __future__ import annotations

from collections import OrderedDict

from teleassist.model.adaptation import Adapter, AdaptOptions
from teleassist.model.inference import Inference
from teleassist.model.user_model import UserModel
from teleassist.schemas import AssistanceDecision, InferenceResult
from teleassist.services.inference.config import AdaptationConfig

KEPT = 4096
"""Known-goal results waiting for their decision; the oldest is dropped beyond this."""


def adapt_options(cfg: AdaptationConfig) -> AdaptOptions:
    return AdaptOptions(
        forgetting=cfg.forgetting,
        max_step=cfg.max_step,
        floor=cfg.floor,
        announce_change=cfg.announce_change,
        max_entropy=cfg.max_entropy,
        motion_only=cfg.motion_only,
        same_channel=cfg.same_channel,
    )


class OnlineAdaptation:
    """One participant's adapter, fed with (known-goal result, decision) pairs."""

    def __init__(self, model: UserModel, options: AdaptOptions, *, frozen: bool = False) -> None:
        self.options = options
        self.adapter = Adapter(model, options)
        self.adapter.frozen = frozen
        self._results: OrderedDict[tuple[int, int, str], InferenceResult] = OrderedDict()
        self.announced: str = ""
        """Digest of the last model this adaptation published (its own announcement must not restart it)."""

    @property
    def frozen(self) -> bool:
        return self.adapter.frozen

    def restart(self, model: UserModel) -> None:
        """A model from elsewhere (a recalibration) became current: adapt from it, with nothing pending."""
        frozen = self.adapter.frozen
        self.adapter = Adapter(model, self.options)
        self.adapter.frozen = frozen
        self._results.clear()

    def on_result(self, result: InferenceResult) -> None:
        if result.form != "known_goal" or not result.inferred or self.adapter.frozen:
            return
        key = (result.origin_ns, result.event_id, result.measured)
        self._results[key] = result
        while len(self._results) > KEPT:
            self._results.popitem(last=False)

    def on_decision(self, decision: AssistanceDecision) -> UserModel | None:
        """The decision on a measured command: its result becomes evidence (never when corrected); the adapted model when it is worth announcing."""
        result = self._results.pop((decision.origin_ns, decision.event_id, decision.measured), None)
        if result is None or self.adapter.frozen:
            return None
        self.adapter.observe_inference(_inference(result), decision.outcome, event_id=decision.event_id)
        if not self.adapter.should_announce():
            return None
        return self.adapter.announce()

    def freeze(self, frozen: bool) -> UserModel | None:
        """Freeze (the gathered blow applied first) or resume; freezing returns the final model when it differs from the announced one."""
        if frozen and not self.adapter.frozen:
            self.adapter.flush()
            moved = self.adapter.pending_change() > 0.0
            self.adapter.frozen = True
            self._results.clear()
            return self.adapter.announce() if moved else None
        self.adapter.frozen = frozen
        return None


def _inference(r: InferenceResult) -> Inference:
    return Inference(
        form=r.form,
        mode=r.mode,
        measured=r.measured,
        inferred=r.inferred,
        entropy=r.entropy,
        labels=tuple(r.labels),
        posterior=tuple(r.posterior),
        evidence=r.evidence,
        optimal_action=r.optimal_action or None,
        model=r.model,
    )
