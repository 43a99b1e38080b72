"""A patient's reference in the profile (`user.reference`: leg length, walking speed, data set): optional, chosen
by dimensionless speed, round-tripped, and refused field by field (with the old file left as it was)."""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from pvitune.profiles import (
    PatientReference,
    ProfileError,
    dump_profile,
    load_profile,
    parse_profile,
    save_profile,
    summarize,
    to_document,
)
from pvitune.reference import BOVI2011, REFERENCE_PATH_ENV, ReferenceChoice

from ..common import example_profile_copy

PAPER_WALK = {"leg_length_m": 0.9, "walking_speed_m_s": 0.8}
"""The paper's 0.8 m/s with a 0.9 m leg: v* 0.27."""


def problems(doc: dict) -> dict[str, tuple[int | None, str]]:
    text = yaml.safe_dump(doc, sort_keys=False)
    with pytest.raises(ProfileError) as info:
        parse_profile(text)
    return {p.path: (p.line, p.message) for p in info.value.problems}


def with_reference(minimal: dict, **fields: object) -> dict:
    doc = copy.deepcopy(minimal)
    doc["user"]["reference"] = fields
    return doc


def test_a_profile_without_a_reference_has_none_and_writes_none(example_text: str):
    p = parse_profile(example_text)
    assert p.reference is None and "reference" not in to_document(p)["user"]
    assert to_document(parse_profile(dump_profile(p))) == to_document(p)
    assert "reference   not given" in summarize(p)


def test_a_reference_round_trips_and_is_chosen_by_dimensionless_speed(minimal: dict):
    p = parse_profile(yaml.safe_dump(with_reference(minimal, **PAPER_WALK), sort_keys=False))
    assert p.reference == PatientReference(0.9, 0.8, "schwartz2008")  # the shipped data set by default
    assert p.reference.dimensionless_speed == pytest.approx(0.269, abs=1e-3)
    assert p.reference.choice == ReferenceChoice("schwartz2008", "Slow")
    text = dump_profile(p)
    again = parse_profile(text)
    assert to_document(again) == to_document(p) and again.reference == p.reference
    assert yaml.safe_load(text)["user"]["reference"] == {**PAPER_WALK, "dataset": "schwartz2008"}
    assert "Schwartz 2008 (children), Slow, v* 0.29: 0.8 m/s with a 0.9 m leg, v* 0.27" in summarize(p)
    faster = parse_profile(yaml.safe_dump(with_reference(minimal, leg_length_m=0.9, walking_speed_m_s=1.3)))
    assert faster.reference is not None and faster.reference.choice.band == "Free"  # v* 0.44


def test_a_local_data_set_is_matched_by_speed_not_by_label(minimal: dict, tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch):
    (tmp_path / BOVI2011.file).write_text("")  # only its presence is checked when choosing
    monkeypatch.setenv(REFERENCE_PATH_ENV, str(tmp_path))
    p = parse_profile(yaml.safe_dump(with_reference(minimal, **PAPER_WALK, dataset="bovi2011")))
    assert p.reference is not None and p.reference.choice == ReferenceChoice("bovi2011", "Very Slow")


def test_bad_references_are_refused_naming_each_field(minimal: dict, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.delenv(REFERENCE_PATH_ENV, raising=False)
    path = "user.reference"
    got = problems(with_reference(minimal, leg_length_m=5, walking_speed_m_s="fast", height_m=1.7))
    assert got[f"{path}.leg_length_m"][1] == "must be <= 1.3"
    assert got[f"{path}.walking_speed_m_s"][1] == "must be a finite number, not text"
    assert "is not a known field" in got[f"{path}.height_m"][1]
    assert got[f"{path}.leg_length_m"][0] is not None  # with its line
    missing = problems(with_reference(minimal, leg_length_m=0.9))
    assert missing[f"{path}.walking_speed_m_s"][1].startswith("is required")
    unknown = problems(with_reference(minimal, **PAPER_WALK, dataset="winter1991"))
    assert unknown[f"{path}.dataset"][1].startswith("'winter1991' is not a reference data set (known: schwartz2008, "
                                                    "bovi2011; readable here: schwartz2008)")
    # A known data set that is not on this machine still loads (the prosthesis never reads it).
    kept = parse_profile(yaml.safe_dump(with_reference(minimal, **PAPER_WALK, dataset="bovi2011")))
    assert kept.reference is not None and kept.reference.dataset == "bovi2011"
    doc = copy.deepcopy(minimal)
    doc["user"]["reference"] = "slow"  # line 7: schema, revision, user, id, display_name, body_mass_kg, reference
    assert problems(doc) == {path: (7, "must be a mapping, not text")}


def test_a_bad_reference_is_not_saved_and_the_old_file_stays(tmp_path: Path):
    path = example_profile_copy(tmp_path)
    before = path.read_bytes()
    profile = load_profile(path)
    with pytest.raises(ProfileError) as info:
        save_profile(path, replace(profile, reference=PatientReference(0.9, 9.0)))
    assert info.value.fields == {"user.reference.walking_speed_m_s": "must be <= 2.5"}
    assert path.read_bytes() == before
    saved = save_profile(path, replace(profile, reference=PatientReference(0.9, 0.8)))
    assert load_profile(path).reference == saved.reference == PatientReference(0.9, 0.8)
