"""Configuration: YAML -> validated dataclasses; errors name the key and what was expected."""

from __future__ import annotations

import subprocess
import sys

import pytest

from gcs_hybrid.cli import main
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
    ({"gains.jump_rule": "V2"},
     "gains.jump_rule: expected one of ('v2', 'paper', 'bounded', 'guarded'), got 'V2'"),
    ({"gains.jump_v2_bound": -0.5}, "gains.jump_v2_bound: expected a number >= 0, got -0.5"),
    ({"controller.level": "torque"}, "controller.level: expected 'kinematic' or 'full'"),
    ({"controller.h0": 0}, "controller.h0: expected +1 or -1, got 0"),
    ({"controller.rate_hz": "fast"}, "controller.rate_hz: expected a finite number, got 'fast'"),
    ({"controller.rate_hz": float("nan")}, "controller.rate_hz: expected a finite number"),
    ({"plant.model": "torque", "controller.level": "kinematic"}, "plant.model: expected 'rate'"),
    ({"mocap.dropouts_s": [[2.0, 1.0]]}, "mocap.dropouts_s[0]: expected a [start, end] pair"),
    ({"vehicle": 3}, "vehicle: expected a mapping"),
    # D10: the field that is wrong is the one named, not the one checked against it.
    ({"plant.physics_rate_hz": 0}, "plant.physics_rate_hz: expected a rate > 0 Hz, got 0.0"),
    # D10: the loop cannot keep more than 100 Hz (10 kHz was accepted and ran at ~107 Hz).
    ({"controller.rate_hz": 10000}, "controller.rate_hz: expected a rate in (0, 100] Hz"),
    ({"controller.rate_hz": 0}, "controller.rate_hz: expected a rate in (0, 100] Hz"),
    # D10: the mocap input listens for poses; udpout gave a traceback when the flight started.
    ({"mocap_input.url": "udpout:127.0.0.1:14541"},
     "mocap_input.url: expected 'udpin:HOST:PORT' with PORT in [0, 65535]"),
    ({"mocap_input.url": "udpin:127.0.0.1:x"}, "mocap_input.url: expected 'udpin:HOST:PORT'"),
    ({"flight.duration_s": -3}, "flight.duration_s: expected a duration > 0 s, got -3.0"),
    ({"flight.geofence_min_m": [1, 2]}, "flight.geofence_min_m: expected a list of 3 values"),
    ({"link.command_retries": 2.5}, "link.command_retries: expected an integer, got 2.5"),
    ({"link.url": 5}, "link.url: expected a string, got 5"),
    ({"plant.disturbance_steps": [3]}, "plant.disturbance_steps[0]: expected a mapping, got 3"),
    ({"mocap.dropouts_s": [1, 2]}, "mocap.dropouts_s[0]: expected a list, got 1"),
    ({"plant.link.upload_loss": 0.1}, "plant.link.upload_loss: unknown key"),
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


@pytest.mark.parametrize(("content", "message"), [
    (b"vehicle:\n  mass_kg: 0.08 \xff\xfe\n", "expected UTF-8 text, got byte 0xff at offset 25"),
    (b"", "expected a mapping of sections at the top level, got an empty file"),
    (b"# only a comment\n", "expected a mapping of sections at the top level, got an empty file"),
    (b"- 1\n- 2\n", "expected a mapping of sections at the top level, got a list"),
    (b"just text\n", "expected a mapping of sections at the top level, got a str"),
    (b"include: 3\n", "include: expected a relative path to a YAML file, got 3"),
    (b"include: bad.yaml\n", "included by itself"),
    (b"vehicle: &v [*v]\n", "expected plain values, got a recursive YAML alias"),
    (b"vehicle: [1, 2\n", "not valid YAML"),
])
def test_bad_files_are_one_line_errors_of_the_cli(tmp_path, capsys, content, message):
    """`gcs-hybrid check FILE`: exit status 2 and one line on stderr naming the file (D10: a
    non-UTF-8 file gave a traceback)."""
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(content)
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err == f"gcs-hybrid: {bad}: {message}\n" or (
        err.startswith(f"gcs-hybrid: {bad}: {message}") and err.count("\n") == 1), err


def test_a_directory_is_not_a_config(tmp_path, capsys):
    assert main(["check", str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"gcs-hybrid: {tmp_path}: cannot read (Is a directory)\n"


def test_the_cli_process_gives_one_line_for_a_non_utf8_file(tmp_path):
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes("vehicle:\n  name: caf\xe9\n".encode("latin-1"))
    done = subprocess.run([sys.executable, "-m", "gcs_hybrid.cli", "check", str(bad)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == f"gcs-hybrid: {bad}: expected UTF-8 text, got byte 0xe9 at offset 20\n"


def test_command_line_overrides_parse_as_yaml():
    assert parse_overrides(["a.b=1", "c.d=[1, 2]", "e=-1", "f=null"]) == {
        "a.b": 1, "c.d": [1, 2], "e": -1, "f": None}
    with pytest.raises(ConfigError, match="expected key=value"):
        parse_overrides(["novalue"])


def test_a_config_round_trips_through_its_plain_dict():
    cfg = load_config("config/scenarios/paper_yaw175_hpos.yaml")
    assert config_from_dict(cfg.to_dict()) == cfg


def test_a_section_given_in_part_keeps_its_own_defaults_for_the_rest():
    """The cascade's xy and z loops default differently: setting one gain of z keeps z's."""
    cfg = config_from_dict({"cascade": {"z": {"vel_p": 5.0}}})
    assert (cfg.cascade.z.p, cfg.cascade.z.vel_p, cfg.cascade.z.vel_i) == (1.0, 5.0, 2.0)
    assert cfg.cascade.xy == config_from_dict({}).cascade.xy
