"""The model store: user models on disk keyed by participant and interface, every version kept.

Layout::

    STORE/<participant>/<interface>/v0001.json   # immutable once written
                                   /v0002.json
                                   /current      # the version in use, e.g. "2"

A saved model is never overwritten: each save takes the next version number
(created exclusively, so two writers cannot collide) and, by default, becomes
current. Saving a model that differs from the current version only in when it
was made (``fitted_at``) returns that version instead of adding a copy, so
re-importing or re-fitting the same data is a no-op. ``current`` lets a lab keep
using an earlier version, for instance when a new fit failed the proficiency
check. Store ids are ``participant/interface/version``.

Only the ``current`` pointer says which version is in use: a version saved as
not current (a fit that failed proficiency) is never used by default, even
when it is the only one, so :meth:`ModelStore.current` raises instead of
guessing. Versions, the pointer and exports are written atomically (a hidden
temporary file, fsync, then a link or rename, then fsync of the folder), so a
crash leaves either the whole file or none; a pointer to a missing version is
reported when it is read, and the next save that becomes current repairs it.
A file is checked against its folder when it is loaded.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import msgspec

from teleassist.lake.layout import fsync_path, write_atomic
from teleassist.model.errors import StoreError
from teleassist.model.user_model import PARTICIPANT_PATTERN, UserModel, load_model
from teleassist.model.vocabulary import ControlMapping
from teleassist.schemas import UserModelAnnouncement

DEFAULT_STORE_ENV = "TELEASSIST_MODEL_STORE"
DEFAULT_STORE = Path(".teleassist") / "models"
"""Used when neither ``--store`` nor ``$TELEASSIST_MODEL_STORE`` is given."""

_NAME = re.compile(PARTICIPANT_PATTERN)


def default_store() -> Path:
    return Path(os.environ.get(DEFAULT_STORE_ENV) or DEFAULT_STORE)


def store_beside(lake: Path, configured: str = "") -> Path:
    """A service's model store: the configured folder, else ``$TELEASSIST_MODEL_STORE``, else ``.teleassist/models`` beside the lake."""
    if configured:
        return Path(configured)
    env = os.environ.get(DEFAULT_STORE_ENV)
    return Path(env) if env else lake.resolve().parent / DEFAULT_STORE


def store_folder(root: Path, participant: str, interface: str) -> Path:
    """``root/participant/interface``, both checked as store keys (no path characters, no leading dot)."""
    for value, what in ((participant, "participant"), (interface, "interface")):
        if not _NAME.match(value):
            raise StoreError(f"{what} {value!r} is not a valid store key (letters, digits, '.', '_', '-'; not starting with '.')")
    return root / participant / interface


@dataclass(frozen=True)
class VersionedFiles:
    """One kind of immutable, numbered file in a store folder, ``<prefix>NNNN.json``, and the pointer to the one in use.

    User models are ``vNNNN.json`` with ``current``; other kinds (intent models) take their own prefix and pointer
    in the same folders, so they never collide.
    """

    prefix: str
    pointer: str

    def numbers(self, folder: Path) -> list[tuple[int, Path]]:
        """Every version in ``folder``, oldest first."""
        pattern = re.compile(rf"^{re.escape(self.prefix)}(\d{{4,}})\.json$")
        found = [(int(m[1]), p) for p in folder.iterdir() if (m := pattern.match(p.name))] if folder.is_dir() else []
        return sorted(found)

    def write_next(self, folder: Path, data: bytes) -> tuple[int, Path]:
        """Write ``data`` as the next free version: atomic and exclusive, so two writers never share a number."""
        folder.mkdir(parents=True, exist_ok=True)
        existing = self.numbers(folder)
        version = existing[-1][0] + 1 if existing else 1
        tmp = folder / f".{self.prefix}-{os.getpid()}-{id(data)}.tmp"
        tmp.write_bytes(data)
        fsync_path(tmp)
        try:
            while True:
                path = folder / f"{self.prefix}{version:04d}.json"
                try:
                    os.link(tmp, path)  # atomic and exclusive: the whole file appears under a free name, or nothing
                    break
                except FileExistsError:
                    version += 1
        finally:
            tmp.unlink()
        fsync_path(folder)
        return version, path

    def in_use(self, folder: Path) -> str | None:
        """What the pointer names (None without a pointer)."""
        pointer = folder / self.pointer
        return pointer.read_text().strip() if pointer.is_file() else None

    def use(self, folder: Path, version: int) -> None:
        """Point at ``version`` (written atomically)."""
        write_atomic(folder / self.pointer, lambda tmp: tmp.write_text(f"{version}\n"))


USER_MODELS = VersionedFiles("v", "current")


@dataclass(frozen=True)
class StoredModel:
    """One version of one participant's model for one interface."""

    participant: str
    interface: str
    version: int
    path: Path

    @property
    def ref(self) -> str:
        return f"{self.participant}/{self.interface}/{self.version}"

    def announcement(self, *, origin_ns: int = 0) -> UserModelAnnouncement:
        """The bus message that this version is in use: the file as stored, so every subscriber loads the same bytes."""
        data = self.path.read_bytes()
        return UserModelAnnouncement(
            participant=self.participant,
            interface=self.interface,
            version=str(self.version),
            digest=hashlib.sha256(data).hexdigest(),
            model_json=data.decode(),
            origin_ns=origin_ns,
        )


class ModelStore:
    """A folder of versioned user models."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def _folder(self, participant: str, interface: str) -> Path:
        return store_folder(self.root, participant, interface)

    def versions(self, participant: str, interface: str) -> list[StoredModel]:
        """Every version, oldest first."""
        return [StoredModel(participant, interface, n, p) for n, p in USER_MODELS.numbers(self._folder(participant, interface))]

    def current(self, participant: str, interface: str) -> StoredModel | None:
        """The version in use, named by the ``current`` pointer; None when nothing is stored.

        Raises :class:`StoreError` when versions exist but none is in use (every
        one was saved as not current), or when the pointer names a missing version.
        """
        versions = self.versions(participant, interface)
        if not versions:
            return None
        folder = self._folder(participant, interface)
        text = USER_MODELS.in_use(folder)
        if text is None:
            have = ", ".join(str(v.version) for v in versions)
            raise StoreError(
                f"no version of {participant}/{interface} in {self.root} is in use: version(s) {have} were saved as not current "
                f"(e.g. a fit that failed proficiency); choose one with `teleassist model use {participant}/{interface}/<version>`"
            )
        chosen = [v for v in versions if str(v.version) == text]
        if not chosen:
            raise StoreError(f"{folder / USER_MODELS.pointer}: names version {text!r}, which is not in the store")
        return chosen[0]

    def _in_use(self, participant: str, interface: str) -> StoredModel | None:
        """The version in use, or None when none is (missing or dangling pointer): what a save compares against."""
        try:
            return self.current(participant, interface)
        except StoreError:
            return None

    def entries(self) -> Iterator[tuple[str, str]]:
        """Every (participant, interface) with at least one version."""
        if not self.root.is_dir():
            return
        for p in sorted(self.root.iterdir()):
            if p.is_dir() and _NAME.match(p.name):
                for i in sorted(p.iterdir()):
                    if i.is_dir() and _NAME.match(i.name) and self.versions(p.name, i.name):
                        yield p.name, i.name

    def save(self, model: UserModel, *, make_current: bool = True) -> tuple[StoredModel, bool]:
        """Store ``model`` as a new version; returns it and whether it was new (False: the current one but for its time)."""
        folder = self._folder(model.participant, model.interface)
        data = model.to_json()
        latest = self._in_use(model.participant, model.interface)
        if latest is not None and _alike(latest.path.read_bytes(), data):
            return latest, False
        version, path = USER_MODELS.write_next(folder, data)
        stored = StoredModel(model.participant, model.interface, version, path)
        if make_current:
            self.set_current(stored)
        return stored, True

    def set_current(self, stored: StoredModel) -> None:
        """Make ``stored`` the version in use (written atomically)."""
        USER_MODELS.use(self._folder(stored.participant, stored.interface), stored.version)

    def find(self, participant: str, interface: str, version: int | None = None) -> StoredModel:
        """A version (default: the current one); the error lists what exists."""
        if version is None:
            found = self.current(participant, interface)
            if found is None:
                have = ", ".join(f"{p}/{i}" for p, i in self.entries()) or "none"
                raise StoreError(f"no model for {participant}/{interface} in {self.root}; stored: {have}")
            return found
        for v in self.versions(participant, interface):
            if v.version == version:
                return v
        have = ", ".join(str(v.version) for v in self.versions(participant, interface)) or "none"
        raise StoreError(f"no version {version} of {participant}/{interface} in {self.root}; versions: {have}")

    def load(
        self,
        participant: str,
        interface: str,
        version: int | None = None,
        *,
        mappings: Mapping[tuple[str, str], ControlMapping] | None = None,
    ) -> UserModel:
        """The model, labelled with its store id; ``mappings`` adds the control mappings of installed interface plugins."""
        stored = self.find(participant, interface, version)
        model = load_model(stored.path, mappings=mappings)
        if (model.participant, model.interface) != (participant, interface):
            raise StoreError(
                f"{stored.path}: the file is the model of {model.participant}/{model.interface}, not of the folder it is in ({participant}/{interface})"
            )
        return model.with_ref(stored.ref)

    def resolve(self, ref: str, *, interface: str | None = None) -> StoredModel:
        """``participant[/interface[/version]]`` (interface defaults to the only one stored, or ``interface``)."""
        parts = ref.split("/")
        if not 1 <= len(parts) <= 3:
            raise StoreError(f"model reference {ref!r} is not participant[/interface[/version]]")
        participant = parts[0]
        if len(parts) >= 2:
            iface = parts[1]
        elif interface:
            iface = interface
        else:
            entries = list(self.entries())
            stored = [i for p, i in entries if p == participant]
            if not stored:
                have = ", ".join(f"{p}/{i}" for p, i in entries) or "none"
                raise StoreError(f"no model for participant {participant!r} in {self.root}; stored: {have}")
            if len(stored) > 1:
                raise StoreError(
                    f"participant {participant!r} has models for {', '.join(stored)} in {self.root}; name one as {participant}/<interface>"
                )
            iface = stored[0]
        version = None
        if len(parts) == 3:
            try:
                version = int(parts[2].lstrip("v"))
            except ValueError:
                raise StoreError(f"model reference {ref!r}: version {parts[2]!r} is not a number") from None
        return self.find(participant, iface, version)


def _alike(stored: bytes, new: bytes) -> bool:
    """Whether two model files differ at most in ``fitted_at``, compared as JSON so no interface plugin is needed to read them."""
    if stored == new:
        return True
    try:
        a, b = msgspec.json.decode(stored), msgspec.json.decode(new)
    except msgspec.DecodeError:
        return False
    for doc in (a, b):
        if isinstance(doc, dict) and isinstance(doc.get("metadata"), dict):
            doc["metadata"].pop("fitted_at", None)
    return a == b
