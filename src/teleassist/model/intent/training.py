"""Train an intent model from labelled blows: per participant, pooled across participants, or pooled then fine-tuned.

The hyper-parameter defaults live here, once (:class:`GruHyper`,
:class:`LogisticHyper`). They are sized for the data there is: tens to a
few hundred blows per participant, so a one-layer GRU with a handful of
hidden units and a strongly regularised linear baseline.
"""

from __future__ import annotations

import datetime as _dt
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from teleassist import __version__
from teleassist.model.errors import FitError
from teleassist.model.intent.blows import Blow
from teleassist.model.intent.features import Standardiser, blow_features, extractor
from teleassist.model.intent.gru import GruWeights
from teleassist.model.intent.logistic import LogisticWeights, fit_logistic, summaries
from teleassist.model.intent.model import POOLED, FeatureSpec, IntentModel, Kind, Mode, Training


@dataclass(frozen=True)
class GruHyper:
    hidden: int = 16
    epochs: int = 150
    lr: float = 0.01
    weight_decay: float = 1e-4
    clip: float = 1.0
    finetune_epochs: int = 60
    finetune_lr: float = 0.003
    anchor: float = 0.01
    """Fine-tuning: weight of anchor/2 · ||θ - θ_pooled||²."""
    own_share: float = 0.25
    """Fine-tuning with rehearsal blows: the share of the loss that the participant's own blows carry."""


@dataclass(frozen=True)
class LogisticHyper:
    l2: float = 0.01
    max_iter: int = 500
    anchor: float = 0.1
    """Fine-tuning: weight of anchor/2 · ||θ - θ_pooled||² (replaces the L2 penalty from zero)."""


def labels_of(interface: str) -> tuple[str, ...]:
    """Φ of an installed interface, canonical order."""
    from teleassist.plugins import load_interface

    return load_interface(interface).spec.actions


def train(
    kind: Kind,
    blows: Sequence[Blow],
    *,
    mode: Mode,
    seed: int = 0,
    participant: str | None = None,
    base: IntentModel | None = None,
    sources: Mapping[str, str] | None = None,
    gru: GruHyper | None = None,
    logistic: LogisticHyper | None = None,
    options: Mapping[str, object] | None = None,
    rehearsal: Sequence[Blow] = (),
) -> IntentModel:
    """A model of ``kind`` trained on the labelled ``blows`` (unlabelled ones are ignored).

    ``mode`` is recorded in the provenance; ``finetune`` needs ``base`` (a
    pooled model of the same kind and interface), keeps its features and
    standardisation, and starts from its weights. ``participant`` defaults
    to the only participant of the blows, or ``pooled``. ``rehearsal`` (GRU
    fine-tuning): blows of the pooled participants trained on alongside the
    own ones, which carry ``own_share`` of the loss, so a handful of blows of
    one or two commands does not teach the model that nothing else exists.
    """
    data = [b for b in blows if b.label is not None]
    if not data:
        raise FitError("no labelled blows to train on")
    interfaces = {b.interface for b in data}
    if len(interfaces) != 1:
        raise FitError(f"blows of several interfaces ({', '.join(sorted(interfaces))}); train one model per interface")
    interface = data[0].interface
    labels = labels_of(interface)
    unknown = sorted({b.label for b in data} - set(labels))  # type: ignore[type-var]
    if unknown:
        raise FitError(f"blow label {unknown[0]!r} is not a command of {interface!r} ({', '.join(labels)})")
    if mode == "finetune":
        if base is None:
            raise FitError("fine-tuning needs the pooled model to start from")
        if (base.kind, base.interface) != (kind, interface):
            raise FitError(f"cannot fine-tune a {base.kind}/{base.interface} model into a {kind}/{interface} one")
        spec = base.features
    else:
        ex = extractor(interface, options)
        spec = FeatureSpec(interface, ex.names, dict(ex.options), Standardiser(np.zeros(len(ex.names)), np.ones(len(ex.names))))
    ex = spec.extractor()
    raw = [blow_features(ex, b.samples) for b in data]
    if mode != "finetune":
        spec = FeatureSpec(interface, spec.names, spec.options, Standardiser.fit(np.vstack(raw)))
    zs = [spec.standardiser(x) for x in raw]
    y = np.array([labels.index(b.label) for b in data])  # type: ignore[arg-type]
    weights: GruWeights | LogisticWeights
    hyper: dict[str, object]
    if kind == "gru":
        from teleassist.model.intent.gru_train import train_gru

        h = gru or GruHyper()
        init = base.weights if mode == "finetune" and base is not None else None
        if isinstance(init, GruWeights) and init.hidden != h.hidden:
            h = GruHyper(**{**asdict(h), "hidden": init.hidden})
        extra = [b for b in rehearsal if b.label is not None] if init is not None else []
        zx = [spec.standardiser(blow_features(ex, b.samples)) for b in extra]
        yx = [labels.index(b.label) for b in extra]  # type: ignore[arg-type]
        share = None
        if extra:
            share = np.concatenate([np.full(len(zs), h.own_share / len(zs)), np.full(len(zx), (1.0 - h.own_share) / len(zx))])
        weights, loss = train_gru(
            zs + zx,
            np.concatenate([y, np.array(yx, dtype=int)]),
            len(labels),
            hidden=h.hidden,
            epochs=h.finetune_epochs if init is not None else h.epochs,
            lr=h.finetune_lr if init is not None else h.lr,
            weight_decay=h.weight_decay,
            clip=h.clip,
            seed=seed,
            init=init,
            anchor=h.anchor,
            weights=share,
        )
        hyper = asdict(h)
    else:
        lh = logistic or LogisticHyper()
        rows = np.vstack([summaries(z) for z in zs])
        row_y = np.concatenate([np.full(len(z), c) for z, c in zip(zs, y)])
        row_w = np.concatenate([np.full(len(z), 1.0 / len(z)) for z in zs])
        init_l = base.weights if mode == "finetune" and base is not None else None
        assert init_l is None or isinstance(init_l, LogisticWeights)
        weights, loss = fit_logistic(rows, row_y, row_w, len(labels), l2=lh.l2, max_iter=lh.max_iter, init=init_l, anchor=lh.anchor)
        hyper = asdict(lh)
    per = Counter(b.participant for b in data)
    trained_on = dict(base.training.blows) if mode == "finetune" and base is not None else {}
    for p, n in per.items():
        trained_on[p] = trained_on.get(p, 0) + n
    owner = participant or (data[0].participant if len(per) == 1 and mode != "pooled" else POOLED)
    model = IntentModel(
        kind=kind,
        participant=owner,
        labels=labels,
        features=spec,
        weights=weights,
        hyper=hyper,
        seed=seed,
        training=Training(
            mode=mode,
            participants=tuple(sorted(trained_on)),
            blows=dict(sorted(trained_on.items())),
            sources={**(base.training.sources if mode == "finetune" and base is not None else {}), **dict(sources or {})},
            loss=float(loss),
            accuracy=0.0,
            trained_at=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            software=f"teleassist {__version__}",
            base=_digest(base) if mode == "finetune" and base is not None else "",
        ),
    )
    accuracy = float(np.mean([end_prediction(model, z) == c for z, c in zip(zs, y)]))
    return _with_accuracy(model, accuracy)


def end_prediction(model: IntentModel, z: np.ndarray) -> int:
    """Index of the argmax at the last sample of one blow's standardised features (vectorised; the tracker gives the same)."""
    w = model.weights
    logits = w.run(z)[-1] if isinstance(w, GruWeights) else summaries(z)[-1] @ w.w.T + w.b
    return int(np.argmax(logits))


def _with_accuracy(model: IntentModel, accuracy: float) -> IntentModel:
    from dataclasses import replace

    return replace(model, training=replace(model.training, accuracy=accuracy))


def _digest(model: IntentModel) -> str:
    from teleassist.model.intent.storage import digest

    return digest(model)
