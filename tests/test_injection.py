"""plant.inject_file (sitl_plant.injection): datagrams injected at vehicle times, in time order;
a file that is not one is a one-line error naming the file and the line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gcs_hybrid.errors import ConfigError
from sitl_plant.injection import Injection, load_injection


def _file(tmp_path: Path, *lines: str) -> Path:
    path = tmp_path / "inject.jsonl"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_datagrams_come_out_in_time_order_when_due_and_are_counted(tmp_path: Path) -> None:
    path = _file(tmp_path, json.dumps({"t": 0.3, "to": "mocap", "hex": "fd01"}),
                 json.dumps({"t": 0.1, "to": "link", "hex": "00"}), "",
                 json.dumps({"t": 0.2, "to": "vehicle", "hex": ""}))
    injection = Injection(path)
    assert injection.due(0.05) == []
    assert [(i.t, i.to, i.data) for i in injection.due(0.2)] == [(0.1, "link", b"\x00"),
                                                                 (0.2, "vehicle", b"")]
    assert [i.data for i in injection.due(10.0)] == [b"\xfd\x01"]
    assert injection.injected == {"link": 1, "mocap": 1, "vehicle": 1}
    assert Injection(None).due(1e9) == []


@pytest.mark.parametrize("line, expected", [
    ('{"t": 1, "to": "link"}', "inject.jsonl:2: expected"),
    ('{"t": 1, "to": "link", "hex": "zz"}', "inject.jsonl:2: expected"),
    ("not json", "inject.jsonl:2: expected"),
    ('{"t": 1, "to": "radio", "hex": "00"}', "inject.jsonl:2: 'to' must be one of"),
])
def test_a_bad_line_is_a_one_line_error_naming_the_file_and_line(tmp_path, line, expected):
    path = _file(tmp_path, json.dumps({"t": 0.0, "to": "link", "hex": "00"}), line)
    with pytest.raises(ConfigError) as err:
        load_injection(path)
    assert expected in str(err.value) and "\n" not in str(err.value)
    assert str(err.value).startswith("plant.inject_file:")


def test_a_missing_file_is_a_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="plant.inject_file: cannot read"):
        load_injection(tmp_path / "absent.jsonl")
