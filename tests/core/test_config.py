import copy

import pytest

from pvitune.control.config import ConfigError, config_from_dict, merge
from pvitune.defaults import default_config_dict


@pytest.fixture
def base():
    return default_config_dict(80.0)


def test_round_trip(base):
    cfg = config_from_dict(base)
    again = config_from_dict(cfg.to_dict())
    assert again.to_dict() == cfg.to_dict()
    assert cfg.body_mass_kg == 80.0 and cfg.passive.stiffness == 0.09 and cfg.passive.damping == 0.075


def test_errors_name_the_field_path(base):
    bad = copy.deepcopy(base)
    bad["impedance"]["stiffness"]["value"][3] = -0.01
    bad["body_mass_kg"] = 5
    bad["limits"] = {"torque_nm": "lots"}
    with pytest.raises(ConfigError) as e:
        config_from_dict(bad)
    assert e.value.fields == {
        "body_mass_kg": "must be >= 20",
        "impedance.stiffness.value[3]": "must be >= 0",
        "limits.torque_nm": "must be a finite number",
    }
    assert str(e.value).startswith("body_mass_kg: must be >= 20")


def test_unknown_fields_and_bad_sections(base):
    with pytest.raises(ConfigError) as e:
        config_from_dict(merge(base, {"limits": {"torqe_nm": 3}, "emg": [1, 2]}))
    assert e.value.fields == {"limits.torqe_nm": "is not a known field", "emg": "must be a mapping or null"}


def test_emg_bisector_must_lie_between_the_slopes(base):
    emg = {"mva_gas": 1, "mva_ta": 1, "m_gas": 3, "m_ta": 0.3, "m0": 5}
    with pytest.raises(ConfigError) as e:
        config_from_dict(merge(base, {"emg": emg}))
    assert list(e.value.fields) == ["emg.m0"]


def test_phase_map_must_be_monotone(base):
    phase = {"x0_deg": -5, "y0_dps": 50, "k_s": 0.15,
             "map": {"phi_deg": [330, 250, 150, 50], "gait_pct": [0, 40, 30, 90]}}
    with pytest.raises(ConfigError) as e:
        config_from_dict(merge(base, {"phase": phase}))
    assert e.value.fields == {"phase.map": "gait_pct must be strictly increasing (the map must be monotone)"}


def test_merge_replaces_lists_and_merges_mappings(base):
    out = merge(base, {"impedance": {"stiffness": {"value": [0.05] * 26}}, "limits": {"torque_nm": 50}})
    assert out["impedance"]["stiffness"]["pct"] == base["impedance"]["stiffness"]["pct"]
    assert out["impedance"]["stiffness"]["value"] == [0.05] * 26
    assert out["impedance"]["damping"] == base["impedance"]["damping"]
    assert config_from_dict(out).limits.torque_nm == 50
    assert "limits" not in base  # merge copies; the base is untouched
