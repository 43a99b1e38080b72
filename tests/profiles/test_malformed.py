"""Broken profiles are refused with the field path, the problem and the line, every problem at once."""

from __future__ import annotations

import pytest
import yaml

from pvitune.profiles import ProfileError, parse_profile


def problems(text: str) -> dict[str, tuple[int | None, str]]:
    with pytest.raises(ProfileError) as info:
        parse_profile(text, "test.yaml")
    return {p.path: (p.line, p.message) for p in info.value.problems}


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def test_yaml_syntax_error_reports_line_and_column():
    text = "schema: pvitune/profile/v1\nuser:\n  id: alice\n  display_name: [unclosed\nimpedance: {}\n"
    with pytest.raises(ProfileError) as info:
        parse_profile(text, "test.yaml")
    (p,) = info.value.problems
    assert p.path == "" and p.message.startswith("YAML syntax")
    assert p.line == 5 and p.column is not None
    assert str(p).startswith("(file) (line 5, column")


def test_tab_indentation_is_a_syntax_error_with_its_line():
    text = "schema: pvitune/profile/v1\nuser:\n\tid: alice\n"
    (p,) = _only(text)
    assert p.line == 3 and "YAML syntax" in p.message


def _only(text: str):
    with pytest.raises(ProfileError) as info:
        parse_profile(text)
    return info.value.problems


def test_out_of_range_knot_names_the_profile_path_and_its_line(example_text):
    start = line_of(example_text, "  stiffness:")
    lines = example_text.splitlines()
    value_line = next(i for i in range(start, len(lines)) if lines[i].strip().startswith("value:"))
    lines[value_line] = lines[value_line].replace("value: [", "value: [-0.5, ").replace(" 0.033, 0.033,", " 0.033,", 1)
    text = "\n".join(lines)
    got = problems(text)
    assert got == {"impedance.stiffness.value[0]": (value_line + 1, "must be >= 0")}


def test_value_in_a_wrapped_list_points_at_its_own_line(example_text):
    doc = yaml.safe_load(example_text)
    doc["impedance"]["damping"]["value"][25] = 5.0  # last knot, on a continuation line of the flow list
    text = yaml.safe_dump(doc, sort_keys=False, width=60, default_flow_style=None)
    line, message = problems(text)["impedance.damping.value[25]"]
    assert message == "must be <= 0.2"
    assert "5.0" in text.splitlines()[line - 1]


def test_wrong_types_are_named_with_their_lines(minimal):
    minimal["user"]["body_mass_kg"] = "seventy"
    minimal["revision"] = "three"
    minimal["controller"] = {"passive": {"stiffness": float("inf")}}
    minimal["device"] = {"id": "osl-1", "endpoints": "tcp/127.0.0.1:7447"}
    minimal["notes"] = ["a", "list"]
    text = yaml.safe_dump(minimal, sort_keys=False)
    got = problems(text)
    assert got["user.body_mass_kg"] == (line_of(text, "body_mass_kg"), "must be a finite number")
    assert got["revision"][1] == "must be a whole number, not text"
    assert got["controller.passive.stiffness"] == (line_of(text, "stiffness: .inf"), "must be a finite number")
    assert got["device.endpoints"][0] == line_of(text, "endpoints")
    assert "must be text, not a list" in got["notes"][1]


def test_yaml_booleans_in_text_fields_get_a_quoting_hint(minimal):
    text = yaml.safe_dump(minimal, sort_keys=False).replace("display_name: Alice", "display_name: no")
    line, message = problems(text)["user.display_name"]
    assert line == line_of(text, "display_name") and "put it in quotes" in message


def test_out_of_range_values_across_sections(minimal):
    minimal["user"]["body_mass_kg"] = 5
    minimal["controller"] = {"limits": {"torque_nm": 500}}
    minimal["calibration_steps"] = {"phase": {"strides_min": 4, "strides_max": 12.5},
                                    "mva": {"contractions": 0}, "cocontraction": {"threshold": 1.5}}
    text = yaml.safe_dump(minimal, sort_keys=False)
    got = {k: v[1] for k, v in problems(text).items()}
    assert got == {
        "user.body_mass_kg": "must be >= 20",
        "controller.limits.torque_nm": "must be <= 200",
        "calibration_steps.phase.strides_min": "must be >= 10",
        "calibration_steps.phase.strides_max": "must be a whole number, not 12.5",
        "calibration_steps.mva.contractions": "must be >= 1",
        "calibration_steps.cocontraction.threshold": "must be <= 0.95",
    }


def test_wizard_heel_threshold_must_clear_the_controller_hysteresis(minimal):
    minimal["controller"] = {"gait": {"heel_hysteresis": 0.3}}
    text = yaml.safe_dump(minimal, sort_keys=False)
    assert problems(text) == {"calibration_steps.phase.heel_threshold": (None, (
        "must be above controller.gait.heel_hysteresis (0.3), or a loaded heel never counts as unloaded again"))}


def test_unknown_fields_anywhere_are_refused(minimal):
    minimal["colour"] = "blue"
    minimal["user"]["age"] = 40
    minimal["controller"] = {"passive": {"stiffnes": 0.1}, "extra": {}}
    minimal["calibration_steps"] = {"mva": {"contractions": 5, "squeeze_s": 2}}
    minimal["history"] = [{"at": "2025-01-01T10:00:00Z", "event": "edit", "who": "me"}]
    text = yaml.safe_dump(minimal, sort_keys=False)
    got = problems(text)
    for path, needle in (("colour", "colour:"), ("user.age", "age:"), ("controller.passive.stiffnes", "stiffnes:"),
                         ("controller.extra", "extra:"), ("calibration_steps.mva.squeeze_s", "squeeze_s"),
                         ("history[0].who", "who:")):
        line, message = got[path]
        assert "is not a known field" in message, path
        assert line == line_of(text, needle), path


def test_missing_sections(minimal):
    del minimal["user"], minimal["impedance"]
    got = {k: v[1] for k, v in problems(yaml.safe_dump(minimal)).items()}
    assert got["user"] == "is required"
    assert got["impedance"].startswith("is required")


def test_missing_field_points_at_its_section(minimal):
    del minimal["user"]["display_name"]
    text = yaml.safe_dump(minimal, sort_keys=False)
    assert problems(text) == {"user.display_name": (line_of(text, "user:"), "is required")}


def test_missing_curve_and_unequal_knots(minimal):
    del minimal["impedance"]["damping"]
    minimal["impedance"]["theta_eq"]["value"].pop()
    got = {k: v[1] for k, v in problems(yaml.safe_dump(minimal)).items()}
    assert got["impedance.damping"] == "must be a mapping"
    assert got["impedance.theta_eq.value"].startswith("must have as many entries as pct")


def test_calibration_sections_are_checked_by_the_controller_rules(example_text):
    doc = yaml.safe_load(example_text)
    doc["emg"]["m0"] = 10.0
    doc["phase"]["map"]["gait_pct"][3] = 1.0
    doc["phase"]["info"]["date"] = "last tuesday"
    doc["emg"]["info"] = ["not", "a", "mapping"]
    text = yaml.safe_dump(doc, sort_keys=False)
    got = {k: v[1] for k, v in problems(text).items()}
    assert got["emg.m0"].startswith("must satisfy m_ta < m0 < m_gas")
    assert "phase.map" in got
    assert got["phase.info.date"].startswith("must be an ISO 8601 date")
    assert got["emg.info"] == "must be a mapping, not a list"


def test_ids_and_endpoints(minimal):
    minimal["user"]["id"] = "alice\n"  # a trailing newline must not slip through the pattern
    minimal["device"] = {"id": "OSL_1", "endpoints": ["tcp/127.0.0.1:99999", "carrier-pigeon"]}
    got = {k: v[1] for k, v in problems(yaml.safe_dump(minimal)).items()}
    assert "is not a user id" in got["user.id"]
    assert "is not a device id" in got["device.id"]
    assert got["device.endpoints[0]"] == "port must be 1..65535"
    assert "is not a Zenoh endpoint" in got["device.endpoints[1]"]


def test_history_entries(minimal):
    minimal["history"] = [
        {"at": "2025-05-01T10:00:00Z", "event": "push", "changed": ["phase"], "device_id": "sim"},
        {"at": "yesterday", "event": "teleport"},
        "not a mapping",
    ]
    got = {k: v[1] for k, v in problems(yaml.safe_dump(minimal)).items()}
    assert got == {"history[0].config_version": "is required for a push",
                   "history[1].at": "must be an ISO 8601 time, e.g. 2025-05-01T10:00:00Z, not 'yesterday'",
                   "history[1].event": "must be one of push, calibration, edit, not 'teleport'",
                   "history[2]": "must be a mapping, not text"}


def test_duplicate_keys_are_refused_with_both_lines():
    text = "schema: pvitune/profile/v1\nuser:\n  id: alice\n  id: bob\n"
    assert problems(text) == {"user.id": (4, "duplicate key (first at line 3); YAML would keep only the last")}


@pytest.mark.parametrize("text, message", [
    ("", "the file is empty"),
    ("# only a comment\n", "the file is empty"),
    ("- a\n- list\n", "a profile is a mapping of sections (schema:, user:, impedance:, ...), not a list"),
    ("a: 1\n---\nb: 2\n", "YAML syntax: expected a single document in the stream but found another document"),
])
def test_not_a_profile_at_all(text, message):
    (p,) = _only(text)
    assert p.message == message


def test_not_utf8_and_alias_bombs_are_refused():
    (p,) = _only(b"user: \xff\xfe\n")
    assert p.message.startswith("not UTF-8 text")
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdef", "bcdefg"))
    (p,) = _only(bomb)
    assert p.message.startswith("document too large")


def test_every_problem_is_reported_in_file_order(minimal):
    minimal["user"]["body_mass_kg"] = 500
    minimal["impedance"]["stiffness"]["value"][2] = -1
    minimal["history"] = [{"at": "2025-05-01T10:00:00Z", "event": "nope"}]
    with pytest.raises(ProfileError) as info:
        parse_profile(yaml.safe_dump(minimal, sort_keys=False))
    paths = [p.path for p in info.value.problems]
    assert paths == ["user.body_mass_kg", "impedance.stiffness.value[2]", "history[0].event"]
    assert [p.line for p in info.value.problems] == sorted(p.line for p in info.value.problems)
    assert info.value.fields["user.body_mass_kg"] == "must be <= 250"


def test_impossible_dates_and_foreign_tags_are_reported_at_their_line(example_text):
    (p,) = _only(example_text.replace("date: '2025-03-12'", "date: 2025-13-45", 1))
    assert p.message.startswith("YAML value: '2025-13-45' is not a valid date or time")
    assert example_text.splitlines()[p.line - 1].strip() == "date: '2025-03-12'"
    (p,) = _only("schema: !!python/object/apply:os.system [echo hi]\n")
    assert p.message.startswith("YAML value: could not determine a constructor") and p.line == 1


@pytest.mark.parametrize("depth", [40, 900, 5000])
def test_deep_nesting_is_refused_not_a_crash(depth):
    (p,) = _only("notes: " + "[" * depth + "]" * depth + "\n")
    assert "nest" in p.message and p.line == 1


def test_a_missing_section_is_reported_once(minimal):
    minimal["user"] = None
    assert problems(yaml.safe_dump(minimal, sort_keys=False)) == {"user": (3, "is required")}
