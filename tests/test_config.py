"""Configuration: YAML -> validated dataclasses; errors name the key and what was expected."""

from __future__ import annotations

import pytest

from gcs_hybrid.config import ConfigError, config_from_dict, load_config, parse_overrides


def test_the_base_config_lists_the_defaults():
    assert load_config("config/sitl.yaml") == config_from_dict({})


def test_dotted_overrides_reach_nested_keys():
    cfg = load_config("config/sitl.yaml", overrides={"vehicle.mass_kg": 0.03})
    assert cfg.vehicle.mass_kg == 0.03
    assert cfg.vehicle.max_thrust_N == 1.37


def test_scenarios_include_the_base_and_override_it():
    cfg = load_config("config/scenarios/paper_yaw185_hneg.yaml")
    assert cfg.controller.h0 == -1
    assert cfg.plant.initial_yaw_deg == 185.0
    assert cfg.gains.kw == 40.0


def test_the_defaults_are_section_7s_gains_and_the_identified_mqx():
    cfg = config_from_dict({})
    g = cfg.gains
    assert (g.kV0, g.kz, g.kp, g.kv, g.k, g.K, g.kw, g.kb2, g.kb1) == (
        0.01, 0.3, 3.0, 6.0, 3.0, 1.0, 40.0, 1.0, 1.0)
    v = cfg.vehicle
    assert (v.mass_kg, v.max_thrust_N, v.max_rate_deg_s, v.lag_pole_hz) == (
        0.08, 1.37, (200.0, 200.0, 300.0), 1.5)


@pytest.mark.parametrize(("overrides", "message"), [
    ({"vehicle.mas_kg": 1.0}, "vehicle.mas_kg: unknown key"),
    ({"vehicle.mass_kg": -1.0}, "vehicle.mass_kg: expected a mass > 0 kg, got -1.0"),
    ({"vehicle.max_rate_deg_s": [1, 2]}, "vehicle.max_rate_deg_s: expected a list of 3 values"),
    ({"gains.beta": 7.0}, "gains.beta: expected a value in (0, kv=6.0), got 7.0"),
    ({"gains.delta": 1.5}, "gains.delta: expected a value in (0, 1)"),
    ({"controller.level": "torque"}, "controller.level: expected 'kinematic' or 'full'"),
    ({"controller.h0": 0}, "controller.h0: expected +1 or -1, got 0"),
    ({"controller.rate_hz": "fast"}, "controller.rate_hz: expected a finite number, got 'fast'"),
    ({"controller.rate_hz": float("nan")}, "controller.rate_hz: expected a finite number"),
    ({"plant.model": "torque", "controller.level": "kinematic"}, "plant.model: expected 'rate'"),
    ({"mocap.dropouts_s": [[2.0, 1.0]]}, "mocap.dropouts_s[0]: expected a [start, end] pair"),
    ({"vehicle": 3}, "vehicle: expected a mapping"),
])
def test_bad_values_name_the_key_and_the_expectation(overrides, message):
    with pytest.raises(ConfigError) as err:
        config_from_dict({}, overrides)
    assert str(err.value).startswith(message)
    assert "\n" not in str(err.value)


def test_unreadable_and_malformed_files_are_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML") as err:
        load_config(bad)
    assert "\n" not in str(err.value)


def test_command_line_overrides_parse_as_yaml():
    assert parse_overrides(["a.b=1", "c.d=[1, 2]", "e=-1", "f=null"]) == {
        "a.b": 1, "c.d": [1, 2], "e": -1, "f": None}
    with pytest.raises(ConfigError, match="expected key=value"):
        parse_overrides(["novalue"])


def test_a_config_round_trips_through_its_plain_dict():
    cfg = load_config("config/scenarios/paper_yaw175_hpos.yaml")
    assert config_from_dict(cfg.to_dict()) == cfg
