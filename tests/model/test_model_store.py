"""The model store: versions kept, saves identical but for their time deduplicated, the current pointer, references and bad keys."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import msgspec
import pytest
from model_strategies import one_hot_model

from teleassist.model.errors import StoreError
from teleassist.model.noise import synthetic_model
from teleassist.model.store import ModelStore


def test_versions_are_kept_and_never_overwritten(tmp_path: Path) -> None:
    store = ModelStore(tmp_path)
    first, new = store.save(one_hot_model("P01"))
    assert new and first.ref == "P01/sip_and_puff/1" and first.path.name == "v0001.json"
    same, new = store.save(one_hot_model("P01"))
    assert not new and same == first
    second, new = store.save(synthetic_model("paper", 0.2, 0.2, participant="P01"))
    assert new and second.version == 2
    assert [v.version for v in store.versions("P01", "sip_and_puff")] == [1, 2]
    assert store.current("P01", "sip_and_puff") == second
    loaded = store.load("P01", "sip_and_puff")
    assert loaded.ref == "P01/sip_and_puff/2" and loaded.metadata.method == "synthetic:paper"
    assert first.path.read_bytes() == one_hot_model("P01").to_json()


def test_a_model_that_differs_only_in_when_it_was_made_is_not_a_new_version(tmp_path: Path) -> None:
    """Re-fitting or re-importing the same data a second later keeps the version; any other metadata change is new."""
    store = ModelStore(tmp_path)
    model = one_hot_model("P01")
    at = lambda when, **more: replace(model, metadata=msgspec.structs.replace(model.metadata, fitted_at=when, **more))  # noqa: E731
    first, _ = store.save(at("2026-12-13T23:59:59+00:00"))
    same, new = store.save(at("2026-12-14T00:00:00+00:00"))
    assert not new and same == first
    changed, new = store.save(at("2026-12-14T00:00:00+00:00", notes="re-fitted after a break"))
    assert new and changed.version == 2


def test_the_current_version_can_be_chosen_and_a_failed_fit_kept_aside(tmp_path: Path) -> None:
    store = ModelStore(tmp_path)
    v1, _ = store.save(one_hot_model("P01"))
    v2, _ = store.save(synthetic_model("paper", 0.2, 0.2, participant="P01"), make_current=False)
    assert store.current("P01", "sip_and_puff") == v1  # the failed fit is stored, not used
    store.set_current(v2)
    assert store.resolve("P01").version == 2
    store.set_current(v1)
    assert store.current("P01", "sip_and_puff") == v1
    (tmp_path / "P01" / "sip_and_puff" / "current").unlink()
    with pytest.raises(StoreError, match=r"no version of P01/sip_and_puff .* is in use"):  # without a pointer: never a guess
        store.current("P01", "sip_and_puff")
    assert store.resolve("P01/sip_and_puff/2") == v2
    assert store.resolve("P01/sip_and_puff/v2") == v2
    assert list(store.entries()) == [("P01", "sip_and_puff")]


def test_store_errors_say_what_exists(tmp_path: Path) -> None:
    store = ModelStore(tmp_path)
    store.save(one_hot_model("P01"))
    with pytest.raises(StoreError, match=r"no model for participant 'P02' in .*; stored: P01/sip_and_puff"):
        store.resolve("P02")
    with pytest.raises(StoreError, match=r"no version 7 of P01/sip_and_puff .*; versions: 1"):
        store.resolve("P01/sip_and_puff/7")
    with pytest.raises(StoreError, match=r"participant '\.\.' is not a valid store key"):
        store.versions("..", "sip_and_puff")
    with pytest.raises(StoreError, match="is not participant"):
        store.resolve("a/b/c/d")
    (tmp_path / "P01" / "sip_and_puff" / "current").write_text("9\n")
    with pytest.raises(StoreError, match="names version '9', which is not in the store"):
        store.current("P01", "sip_and_puff")


def test_a_taken_version_number_is_skipped_not_overwritten(tmp_path: Path) -> None:
    store = ModelStore(tmp_path)
    store.save(one_hot_model("P01"))
    folder = tmp_path / "P01" / "sip_and_puff"
    (folder / "v0002.json").write_bytes(b"written by another process")
    stored, _ = store.save(synthetic_model("paper", 0.1, 0.1, participant="P01"))
    assert stored.version == 3
    assert (folder / "v0002.json").read_bytes() == b"written by another process"


def test_a_first_fit_saved_as_not_current_is_never_used(tmp_path: Path) -> None:
    """The reported hazard: the only version, saved as not current (it failed proficiency), became the model in use."""
    store = ModelStore(tmp_path)
    failed, _ = store.save(synthetic_model("paper", 0.6, 0.6, participant="P01"), make_current=False)
    with pytest.raises(StoreError, match=r"version\(s\) 1 were saved as not current .* `teleassist model use P01/sip_and_puff/<version>`"):
        store.current("P01", "sip_and_puff")
    with pytest.raises(StoreError, match="is in use"):
        store.load("P01", "sip_and_puff")
    assert store.load("P01", "sip_and_puff", 1).ref == failed.ref  # still there, by explicit version
    assert store.current("P02", "sip_and_puff") is None  # nothing stored at all
    good, _ = store.save(one_hot_model("P01"))
    assert store.current("P01", "sip_and_puff") == good


def test_a_dangling_pointer_is_reported_and_the_next_save_repairs_it(tmp_path: Path) -> None:
    store = ModelStore(tmp_path)
    store.save(one_hot_model("P01"))
    (tmp_path / "P01" / "sip_and_puff" / "current").write_text("9\n")
    with pytest.raises(StoreError, match="names version '9'"):
        store.current("P01", "sip_and_puff")
    stored, new = store.save(synthetic_model("paper", 0.2, 0.2, participant="P01"))
    assert new and store.current("P01", "sip_and_puff") == stored
    aside, _ = store.save(synthetic_model("paper", 0.3, 0.3, participant="P01"), make_current=False)
    assert aside.version == 3 and store.current("P01", "sip_and_puff") == stored


def test_a_file_is_checked_against_its_folder(tmp_path: Path) -> None:
    store = ModelStore(tmp_path)
    stored, _ = store.save(one_hot_model("P01"))
    other = tmp_path / "P02" / "sip_and_puff"
    other.mkdir(parents=True)
    (other / "v0001.json").write_bytes(stored.path.read_bytes())  # P01's model copied into P02's folder
    (other / "current").write_text("1\n")
    with pytest.raises(StoreError, match="is the model of P01/sip_and_puff, not of the folder it is in \\(P02/sip_and_puff\\)"):
        store.load("P02", "sip_and_puff")


def test_writes_leave_no_temporary_files_and_never_a_partial_version(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    store = ModelStore(tmp_path)
    store.save(one_hot_model("P01"))
    folder = tmp_path / "P01" / "sip_and_puff"
    assert sorted(p.name for p in folder.iterdir()) == ["current", "v0001.json"]

    def crash(src: object, dst: object) -> None:
        raise OSError("disk gone")

    monkeypatch.setattr(os, "link", crash)  # a crash before the version is in place
    with pytest.raises(OSError):
        store.save(synthetic_model("paper", 0.2, 0.2, participant="P01"))
    assert sorted(p.name for p in folder.iterdir()) == ["current", "v0001.json"]  # no v0002 at all, no temporary left
    assert store.current("P01", "sip_and_puff").version == 1
