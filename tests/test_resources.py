"""``core.resources``: the shipped configs and data, and how a given path is read.

The reference is the checkout's ``configs/`` and ``data/`` (in a checkout the shipped folders
are links to them); tests/test_packaging.py checks the same inside an installed wheel.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from core import resources

REPO = Path(__file__).resolve().parent.parent


def test_that_the_shipped_folders_are_the_checkouts():
    assert resources.config_path().resolve() == (REPO / "configs").resolve()
    assert resources.data_path().resolve() == (REPO / "data").resolve()
    mission = resources.config_path("missions", "thesis-no-wind.yaml")
    assert mission.read_bytes() == (REPO / "configs/missions/thesis-no-wind.yaml").read_bytes()
    table = resources.data_path("table_4_1_parameters.csv")
    assert table.read_bytes() == (REPO / "data/table_4_1_parameters.csv").read_bytes()


def test_that_a_folder_lists_the_names_of_its_files():
    assert resources.config_names("links") == sorted(
        p.stem for p in (REPO / "configs" / "links").glob("*.yaml"))
    assert resources.config_names("fnn", ".npz") == [
        "compensation_2_30_1", "default_controller", "imitation_controller"]
    assert resources.config_names("no-such-folder") == []


def test_that_an_unknown_shipped_folder_is_an_error():
    with pytest.raises(ValueError, match="unknown shipped folder 'docs'"):
        resources.shipped_dir("docs")


def test_that_a_given_path_is_read_from_the_current_folder_first(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shipped = resources.resolve("configs/vehicles/poyi2014.yaml")
    assert shipped == resources.config_path("vehicles", "poyi2014.yaml")
    assert shipped.is_file()
    assert resources.resolve("data/table_6_1_vertical_thrust.csv").is_file()
    # the user's own copy, relative to the current folder, wins over the shipped one
    (tmp_path / "configs" / "vehicles").mkdir(parents=True)
    (tmp_path / "configs" / "vehicles" / "poyi2014.yaml").write_text("name: mine\n")
    assert resources.resolve("configs/vehicles/poyi2014.yaml") == Path(
        "configs/vehicles/poyi2014.yaml")
    # other relative paths and absolute ones come back as given, existing or not
    assert resources.resolve("elsewhere/v.yaml") == Path("elsewhere/v.yaml")
    assert resources.resolve(tmp_path / "nope.yaml") == tmp_path / "nope.yaml"
    assert resources.resolve("configs/vehicles/nope.yaml") == resources.config_path(
        "vehicles", "nope.yaml")


def test_that_a_shipped_file_is_named_as_in_the_repository():
    path = resources.config_path("missions", "thesis-no-wind.yaml")
    assert resources.display(path) == "configs/missions/thesis-no-wind.yaml"
    assert resources.display(path.resolve()) == "configs/missions/thesis-no-wind.yaml"
    assert resources.display(resources.data_path("x.csv")) == "data/x.csv"
    assert resources.display("my/mission.yaml") == "my/mission.yaml"
    assert resources.display("/tmp/m.yaml") == "/tmp/m.yaml"
