"""The parameter framework: ROS 2 params files in, validated frozen dataclasses out."""

from dataclasses import dataclass
from pathlib import Path

import pytest

from nbt_common.params import ConfigError, exit_on_config_error, load, param, specs


@dataclass(frozen=True)
class Example:
    t_s: float = param(0.01, "control period", unit="s", min=1e-4, max=1.0, ref="ch. 18")
    mode: str = param("thesis", "touchdown rule", choices=("thesis", "load"))
    target: tuple[float, ...] = param([0.1, 0.0, 0.0], "foot target", unit="m", length=3)
    count: int = param(3, "a count", min=1)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "p.yaml"
    path.write_text(text)
    return path


def test_defaults_and_specs() -> None:
    assert load(Example, "node") == Example()
    names = [s.name for s in specs(Example)]
    assert names == ["t_s", "mode", "target", "count"]
    assert specs(Example)[0].full_description == "control period [s] (ch. 18)"


def test_values_are_read_and_coerced(tmp_path: Path) -> None:
    path = write(tmp_path, "node:\n  ros__parameters:\n    t_s: 1\n    target: [0.2, 0, 0.1]\n")
    got = load(Example, "node", path)
    assert got.t_s == 1.0 and isinstance(got.t_s, float)
    assert got.target == (0.2, 0.0, 0.1)


def test_wildcard_section_applies(tmp_path: Path) -> None:
    path = write(tmp_path, "/**:\n  ros__parameters:\n    count: 5\n")
    assert load(Example, "node", path).count == 5


@pytest.mark.parametrize(
    ("body", "key", "value"),
    [
        ("node:\n  ros__parameters:\n    t_s: 5.0\n", "t_s", 5.0),
        ("node:\n  ros__parameters:\n    t_s: .nan\n", "t_s", float("nan")),
        ("node:\n  ros__parameters:\n    tee_s: 0.1\n", "tee_s", 0.1),
        ("node:\n  ros__parameters:\n    mode: other\n", "mode", "other"),
        ("node:\n  ros__parameters:\n    target: [1, 2]\n", "target", [1, 2]),
        ("node:\n  ros__parameters:\n    count: 1.5\n", "count", 1.5),
        ("node:\n  ros__parameters:\n    count: true\n", "count", True),
    ],
)
def test_bad_values_name_file_key_and_value(tmp_path: Path, body: str, key: str, value: object) -> None:
    path = write(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        load(Example, "node", path)
    assert err.value.source == str(path) and err.value.key == key
    assert repr(value) in str(err.value) or str(value) in str(err.value)


def test_malformed_yaml_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "node: [unclosed\n")
    with pytest.raises(SystemExit) as ex, exit_on_config_error("prog"):
        load(Example, "node", path)
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert str(path) in err and "malformed YAML" in err and err.count("\n") == 1


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        load(Example, "node", tmp_path / "absent.yaml")
