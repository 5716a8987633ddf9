"""System files: loading, defaults, and one-line errors for bad input."""

import math

import pytest

from mdwrinkle.errors import ParameterError
from mdwrinkle.parameters import (
    SYSTEMS_DIR,
    ModelParameters,
    SystemParameters,
    load_system,
    system_from_dict,
)


def test_every_shipped_system_loads():
    files = sorted(SYSTEMS_DIR.glob("*.toml"))
    assert files, "no system files shipped"
    for path in files:
        assert isinstance(load_system(path), SystemParameters)


def test_fig5_numbers():
    system = load_system(SYSTEMS_DIR / "fig5.toml")
    m = system.model
    assert (m.N, m.R0, m.a3, m.V1, m.V2, m.V3) == (200, 15.0, 0.3, 50.0, 2.0, 30.0)
    assert system.protocol.delta == 1e-5


def test_empty_file_gives_documented_defaults(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text("")
    assert load_system(path) == SystemParameters()


def test_stress_free_rest_lengths():
    m = ModelParameters(N=7, R0=2.0, a3=0.5)
    assert m.a1 == pytest.approx(2 * 2.5 * math.sin(math.pi / 7))
    assert m.a2_0 == pytest.approx(2 * 2.0 * math.sin(math.pi / 7))
    assert m.a2_at(0.1) == pytest.approx(0.9 * m.a2_0)


def test_integers_are_accepted_for_floats():
    system = system_from_dict({"model": {"R0": 10}})
    assert isinstance(system.model.R0, float)


@pytest.mark.parametrize("data, key, accepted", [
    ({"model": {"N": 3}}, "model.N", ">= 4"),
    ({"model": {"N": 10.0}}, "model.N", "expected int"),
    ({"model": {"N": True}}, "model.N", "expected int"),
    ({"model": {"R0": -1.0}}, "model.R0", "> 0"),
    ({"model": {"a3": 0}}, "model.a3", "> 0"),
    ({"model": {"J": -0.1}}, "model.J", ">= 0"),
    ({"model": {"V2": float("nan")}}, "model.V2", "finite"),
    ({"model": {"V3": float("inf")}}, "model.V3", "finite"),
    ({"model": {"V1": "50"}}, "model.V1", "expected float"),
    ({"model": {"bending": "angle"}}, "model.bending", "neighbor"),
    ({"model": {"radius": 3.0}}, "model.radius", "unknown key"),
    ({"protocol": {"delta": 0.0}}, "protocol.delta", "0 < value < 1"),
    ({"protocol": {"delta": 1.0}}, "protocol.delta", "0 < value < 1"),
    ({"protocol": {"max_strain": 1.0}}, "protocol.max_strain", "0 < value < 1"),
    ({"protocol": {"report_every": 0}}, "protocol.report_every", ">= 1"),
    ({"protocol": {"symmetry_breaking": "none"}}, "protocol.symmetry_breaking", "kick"),
    ({"noise": {"seed": -1}}, "noise.seed", ">= 0"),
    ({"noise": {"amplitude": -1e-6}}, "noise.amplitude", ">= 0"),
    ({"nosie": {}}, "nosie", "unknown table"),
])
def test_bad_values_name_the_key_and_the_range(data, key, accepted):
    with pytest.raises(ParameterError) as info:
        system_from_dict(data)
    message = str(info.value)
    assert message.startswith(key) and accepted in message and "\n" not in message


def test_bad_file_is_reported_with_its_path(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[model]\nN = 2\n")
    with pytest.raises(ParameterError, match=r"bad.toml: model.N: got 2; accepted: an integer >= 4"):
        load_system(path)
    path.write_text("[model\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_system(path)
    with pytest.raises(ParameterError, match="no such system file"):
        load_system(tmp_path / "missing.toml")


def test_replace_revalidates():
    system = SystemParameters()
    assert system.replace(model={"J": 2.0}).model.J == 2.0
    with pytest.raises(ParameterError, match="model.J"):
        system.replace(model={"J": -2.0})


def test_unknown_platform_lists_the_available_ones():
    from mdwrinkle.openmm_system import get_platform

    with pytest.raises(ParameterError, match=r"protocol.platform: no OpenMM platform 'Warp'; available: .*CPU"):
        get_platform("Warp")
