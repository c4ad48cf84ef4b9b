"""Training of the intent GRU with PyTorch (the optional extra ``teleassist[intent]``); imported only to train.

Full batch over every training blow (zero-padded: the GRU is causal, so the
outputs within a blow never see its padding, and the loss masks the rest), Adam, the label at
every sample of a blow (cross-entropy per sample, each blow weighing the
same: a causal loss that asks for the right answer as early as the samples
allow), gradient-norm clipping. Fine-tuning starts from given weights and
adds anchor/2 · ||θ - θ_start||², so a few blows of one person adapt a
pooled model without forgetting it. Deterministic given the seed: one
thread, ``torch.manual_seed``, deterministic algorithms.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from teleassist.errors import TeleassistError
from teleassist.model.intent.gru import GruWeights

INSTALL_HINT = "training a GRU needs PyTorch: pip install 'teleassist[intent]' (inference does not)"


class TorchMissing(TeleassistError):
    """PyTorch is not installed, and only training needs it."""


def _torch():  # type: ignore[no-untyped-def]
    try:
        import torch
    except ImportError:
        raise TorchMissing(INSTALL_HINT) from None
    return torch


def train_gru(
    xs: Sequence[np.ndarray],
    y: np.ndarray,
    n_classes: int,
    *,
    hidden: int,
    epochs: int,
    lr: float,
    weight_decay: float,
    clip: float,
    seed: int,
    init: GruWeights | None = None,
    anchor: float = 0.0,
    weights: np.ndarray | None = None,
) -> tuple[GruWeights, float]:
    """Train on standardised feature sequences ``xs`` with blow labels ``y``; returns the weights and the final mean loss.

    ``weights`` gives each blow's share of the loss (default: equal).
    """
    torch = _torch()
    threads = torch.get_num_threads()
    deterministic = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    try:
        share = np.full(len(xs), 1.0 / len(xs)) if weights is None else np.asarray(weights, dtype=np.float64) / np.sum(weights)
        return _train(torch, xs, y, n_classes, hidden, epochs, lr, weight_decay, clip, seed, init, anchor, share)
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)


def _train(torch, xs, y, n_classes, hidden, epochs, lr, weight_decay, clip, seed, init, anchor, share):  # type: ignore[no-untyped-def]
    from torch import nn

    torch.manual_seed(seed)
    d = xs[0].shape[1]
    gru = nn.GRU(d, hidden, num_layers=1, batch_first=True).double()
    out = nn.Linear(hidden, n_classes).double()
    if init is not None:
        with torch.no_grad():
            for param, value in zip(_params(gru, out), _arrays(init)):
                param.copy_(torch.from_numpy(value))
    start = [p.detach().clone() for p in _params(gru, out)]
    lengths = torch.tensor([len(x) for x in xs])
    t_max = int(lengths.max())
    batch = torch.zeros(len(xs), t_max, d, dtype=torch.float64)
    for i, x in enumerate(xs):
        batch[i, : len(x)] = torch.from_numpy(np.ascontiguousarray(x))
    mask = torch.arange(t_max)[None, :] < lengths[:, None]
    per_sample = mask.double() / lengths[:, None].double() * torch.from_numpy(share)[:, None]  # a blow's samples share its weight
    target = torch.from_numpy(np.asarray(y, dtype=np.int64))[:, None].expand(-1, t_max)
    optimiser = torch.optim.Adam(_params(gru, out), lr=lr, weight_decay=weight_decay)
    loss_fn = nn.CrossEntropyLoss(reduction="none")
    loss_value = float("nan")
    for _ in range(epochs):
        optimiser.zero_grad()
        logits = out(gru(batch)[0])  # past a blow's end the GRU runs on padding, but those outputs are masked out
        loss = (loss_fn(logits.reshape(-1, n_classes), target.reshape(-1)).reshape(len(xs), t_max) * per_sample).sum()
        if anchor and init is not None:
            loss = loss + 0.5 * anchor * sum(((p - p0) ** 2).sum() for p, p0 in zip(_params(gru, out), start))
        loss.backward()
        nn.utils.clip_grad_norm_(_params(gru, out), clip)
        optimiser.step()
        loss_value = float(loss.detach())
    arrays = [p.detach().numpy().copy() for p in _params(gru, out)]
    return GruWeights(*arrays), loss_value


def _params(gru, out) -> list:  # type: ignore[no-untyped-def]
    """In the order of :class:`GruWeights`' fields."""
    return [gru.weight_ih_l0, gru.weight_hh_l0, gru.bias_ih_l0, gru.bias_hh_l0, out.weight, out.bias]


def _arrays(w: GruWeights) -> list[np.ndarray]:
    return [np.ascontiguousarray(a, dtype=np.float64) for a in (w.w_ih, w.w_hh, w.b_ih, w.b_hh, w.w_out, w.b_out)]
