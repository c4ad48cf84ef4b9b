"""Reading the pool of a population prior: the models of other participants, from a store, a folder or a lake.

- ``store``: the version in use of every participant's model for the
  interface in a :class:`~teleassist.model.store.ModelStore` (participants
  with no version in use are left out, as nothing of theirs is in use);
- ``folder``: every ``*.json`` model file of a folder, teleassist or
  2020-study format (the fixture pack's ``models/``), the file's stem as the
  participant when the file does not name one;
- ``lake``: the latest :class:`~teleassist.schemas.UserModelAnnouncement` of
  every participant for the interface in the lake's ``model`` stream, its
  digest checked against the document it carries.

The participant being fitted is always left out (``exclude``): nobody is
their own population. Only full calibrations are pooled: a partial one
already holds a prior, and an adapted one drifted away from its
calibration, so pooling either would count the population twice. Models of another interface are left out too; a
model of the interface with another task or other measured labels is an
error when the prior is estimated.
"""

from __future__ import annotations

import hashlib
from collections.abc import Collection
from pathlib import Path
from typing import Literal

from teleassist.model.calibration_status import calibration_status
from teleassist.model.errors import ModelError, StoreError
from teleassist.model.priors import PoolMember
from teleassist.model.store import ModelStore
from teleassist.model.user_model import UserModel

PoolKind = Literal["store", "folder", "lake"]
POOL_KINDS: tuple[PoolKind, ...] = ("store", "folder", "lake")


def pool_from_store(root: str | Path, interface: str, *, exclude: Collection[str] = ()) -> list[PoolMember]:
    """The version in use of every other participant's ``interface`` model in the store at ``root``."""
    store = ModelStore(root)
    if not store.root.is_dir():
        raise StoreError(f"{store.root}: no model store there")
    members = []
    for participant, iface in store.entries():
        if iface != interface or participant in exclude:
            continue
        try:
            stored = store.find(participant, iface)
        except StoreError:  # no version in use: nothing of theirs is in use, so nothing of theirs is pooled
            continue
        data = stored.path.read_bytes()
        model = store.load(participant, iface, stored.version)
        if not _poolable(model):
            continue
        members.append(PoolMember(stored.ref, hashlib.sha256(data).hexdigest(), model))
    return members


def pool_from_folder(folder: str | Path, interface: str, *, exclude: Collection[str] = ()) -> list[PoolMember]:
    """Every model file ``*.json`` of ``folder`` for ``interface`` (teleassist's format or an installed model format), but those of ``exclude``."""
    from teleassist.plugins import read_model_file  # the installed model formats are plugins

    folder = Path(folder)
    if not folder.is_dir():
        raise ModelError(f"{folder}: not a folder of model files")
    members = []
    for path in sorted(folder.glob("*.json")):
        model = read_model_file(path, participant=path.stem)
        if model.interface != interface or model.participant in exclude or path.stem in exclude or not _poolable(model):
            continue
        members.append(PoolMember(str(path), hashlib.sha256(path.read_bytes()).hexdigest(), model))
    return members


def pool_from_lake(lake: str | Path, interface: str, *, exclude: Collection[str] = ()) -> list[PoolMember]:
    """The latest full-calibration model announced for every other participant and ``interface`` in the lake's ``model`` stream."""
    from teleassist.lake import layout
    from teleassist.lake.reader import read_stream
    from teleassist.schemas import Stream, UserModelAnnouncement

    lake = Path(lake)
    if not lake.is_dir():
        raise ModelError(f"{lake}: no lake there")
    latest: dict[str, tuple[int, PoolMember]] = {}
    for session in layout.sessions(lake):
        for recv_ns, _, msg in read_stream(lake, session, Stream.MODEL):
            if not isinstance(msg, UserModelAnnouncement) or msg.interface != interface or msg.participant in exclude:
                continue
            where = f"lake {lake}, session {session}, model of {msg.participant} version {msg.version}"
            if not msg.model_json:
                raise ModelError(f"{where}: the announcement carries no model document")
            data = msg.model_json.encode()
            digest = hashlib.sha256(data).hexdigest()
            if msg.digest and msg.digest != digest:
                raise ModelError(f"{where}: the document's sha256 {digest[:12]}… differs from the announced digest {msg.digest[:12]}…")
            model = UserModel.from_json(data, where=where)
            if _poolable(model) and (msg.participant not in latest or recv_ns >= latest[msg.participant][0]):
                member = PoolMember(f"{session}:{msg.participant}/{interface}/{msg.version}", digest, model)
                latest[msg.participant] = (recv_ns, member)
    return [member for _, (_, member) in sorted(latest.items())]


def _poolable(model: UserModel) -> bool:
    status = calibration_status(model)
    return status.full and not status.adapted


def read_pool(location: str | Path, kind: PoolKind, interface: str, *, exclude: Collection[str] = ()) -> list[PoolMember]:
    """The pool at ``location`` of the given kind (see the module docstring)."""
    readers = {"store": pool_from_store, "folder": pool_from_folder, "lake": pool_from_lake}
    if kind not in readers:
        raise ModelError(f"unknown prior pool kind {kind!r}; expected one of {', '.join(POOL_KINDS)}")
    return readers[kind](location, interface, exclude=exclude)


def guess_kind(location: str | Path) -> PoolKind:
    """``store`` for a folder of participant/interface/vNNNN.json, ``folder`` for one with ``*.json`` files, else ``lake``."""
    path = Path(location)
    if any(path.glob("*.json")):
        return "folder"
    if any(path.glob("*/*/v[0-9][0-9][0-9][0-9]*.json")):
        return "store"
    return "lake"
