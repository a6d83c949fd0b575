"""The asset registry: mirror lookups verified by sha256, clear errors offline, the `parc models` command."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from parc import assets
from parc.cli import main
from parc.errors import AssetError


def test_mirror_files_are_verified_and_used_in_place(shared_data: Path) -> None:
    files = assets.fetch("yolo-fastest-1.1-xl")
    assert set(files) == {"yolo-fastest-1.1-xl.cfg", "yolo-fastest-1.1-xl.weights", "coco.names"}
    assert files["coco.names"] == shared_data / "models" / "coco.names"
    assert assets.is_present("yolo-fastest-1.1-xl")
    assert assets.fetch_file("parc-pr-exp2", "bibliotheque_plan.txt").read_text().startswith("Goals(")


def test_declared_sizes_match_the_files(shared_data: Path) -> None:
    for a in assets.ASSETS.values():
        for f in a.files:
            assert (shared_data / f.mirror_path).stat().st_size == f.size, f.name


def test_unknown_asset_and_file_name_the_valid_ones() -> None:
    with pytest.raises(
        AssetError, match=re.escape("expected one of: parc-pr-exp2, yolo-fastest-1.1, yolo-fastest-1.1-xl")
    ):
        assets.fetch("yolo")
    with pytest.raises(AssetError, match=re.escape("has no file 'x.cfg'")):
        assets.fetch_file("yolo-fastest-1.1", "x.cfg")


def test_corrupt_mirror_copy_is_refused(tmp_path: Path, shared_data: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "coco.names").write_text("not the coco names\n")
    monkeypatch.setenv("PARC_ASSET_MIRROR", str(tmp_path))
    with pytest.raises(AssetError, match="does not match its sha256"):
        assets.fetch_file("yolo-fastest-1.1", "coco.names")
    assert not assets.is_present("yolo-fastest-1.1")


def test_offline_without_cache_names_asset_url_and_how_to_fetch(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import pooch

    def offline(*_: object, **__: object) -> str:
        raise ConnectionError("network is unreachable")

    monkeypatch.setenv("PARC_ASSET_MIRROR", str(tmp_path / "empty-mirror"))
    monkeypatch.setenv("PARC_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(pooch, "retrieve", offline)
    with pytest.raises(AssetError) as info:
        assets.fetch_file("parc-pr-exp2", "bibliotheque_plan.txt")
    text = str(info.value)
    assert "parc-pr-exp2" in text
    assert "https://raw.githubusercontent.com/jean-massardi/PARC-PR/" in text
    assert "parc models fetch parc-pr-exp2" in text


def test_a_cached_copy_is_used_without_the_mirror(
    tmp_path: Path, shared_data: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("PARC_ASSET_MIRROR")
    monkeypatch.setenv("PARC_CACHE_DIR", str(tmp_path))
    assert not assets.is_present("parc-pr-exp2")
    dest = assets.asset_dir("parc-pr-exp2")
    dest.mkdir(parents=True)
    shutil.copy(shared_data / "plan-libraries/parc-pr/bibliotheque_plan.txt", dest / "bibliotheque_plan.txt")
    assert assets.is_present("parc-pr-exp2")
    assert assets.fetch_file("parc-pr-exp2", "bibliotheque_plan.txt") == dest / "bibliotheque_plan.txt"


def test_models_cli(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["models", "list", "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert {r["name"] for r in rows} == set(assets.ASSETS)
    assert all(r["present"] for r in rows)
    assert main(["models", "path", "yolo-fastest-1.1", "coco.names"]) == 0
    assert capsys.readouterr().out.strip().endswith("coco.names")
    assert main(["models", "fetch", "all"]) == 0
    assert "coco.names" in capsys.readouterr().err
    assert main(["models", "path", "nope"]) == 2
    assert "unknown asset 'nope'" in capsys.readouterr().err
