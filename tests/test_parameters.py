"""System files: loading, defaults, and one-line errors for bad input."""

import math
import subprocess
import sys

import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from helpers.scenarios import FINITE, TINY, merged, one_line, run_cli, system_file, toml
from helpers.systems import finite_rate_defaults
from mdwrinkle.errors import ParameterError
from mdwrinkle.config.limits import MEMORY_LIMIT_VARIABLE, estimated_memory_bytes
from mdwrinkle.config.schema import (
    DEFAULT_SYSTEM,
    SYSTEMS_DIR,
    EventParameters,
    ModelParameters,
    NoiseParameters,
    ProtocolParameters,
    SystemParameters,
    load_system,
    default_system,
    system_from_dict,
)
from mdwrinkle.runner.shrink_run import run_shrink
from helpers.timeouts import SAFETY_NET_S


def test_every_shipped_system_loads():
    """Each shipped file loads, and every value it sets is the value the system holds."""
    files = sorted(SYSTEMS_DIR.glob("*.toml")) + [DEFAULT_SYSTEM]
    assert len(files) >= 5, files
    defaults = default_system().to_dict()
    for path in files:
        system = load_system(path)
        with path.open("rb") as handle:
            written = tomllib.load(handle)
        loaded = system.to_dict()
        assert written, f"{path} sets nothing"
        for section, values in written.items():
            for key, value in values.items():
                assert loaded[section][key] == value, f"{path}: {section}.{key}"
        # keys the file leaves out take the packaged default system's values
        for section, values in defaults.items():
            for key, value in values.items():
                if key not in written.get(section, {}):
                    assert loaded[section][key] == value, f"{path}: {section}.{key}"


def test_fig5_numbers():
    system = load_system(SYSTEMS_DIR / "fig5.toml")
    m = system.model
    assert (m.N, m.R0, m.a3, m.V1, m.V2, m.V3) == (200, 15.0, 0.3, 50.0, 2.0, 30.0)
    assert system.protocol.delta == 1e-5


def test_empty_file_is_the_packaged_default_system(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text("")
    assert load_system(path) == default_system()
    assert default_system() != SystemParameters()  # the dataclass defaults are another system


def test_a_partial_file_is_the_default_system_with_its_keys(tmp_path):
    """A file holding only [model] J = 0.05 is the default system with J = 0.05
    (s_c = 0.1998, n = 21), not the dataclass defaults' model (s_c = 0.0780, n = 100)."""
    path = tmp_path / "j.toml"
    path.write_text("[model]\nJ = 0.05\n")
    assert load_system(path) == default_system().replace(model={"J": 0.05})
    # a key the file sets wins over the default file's, table by table
    path.write_text("[protocol]\nkind = \"quasistatic\"\n[noise]\nseed = 3\n")
    system = load_system(path)
    assert (system.protocol.kind, system.noise.seed) == ("quasistatic", 3)
    assert system.model == default_system().model
    # delta, which the default file leaves to the protocol, is the quasi-static protocol's
    assert system.protocol.delta == 1e-5 != default_system().protocol.delta
    path.write_text("model = 3\n")
    with pytest.raises(ParameterError, match="model: expected a table"):
        load_system(path)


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
    ({"protocol": {"delta": -1e-3}}, "protocol.delta", "0 <= value < 1"),
    ({"protocol": {"delta": 1.0}}, "protocol.delta", "0 <= value < 1"),
    ({"protocol": {"max_strain": 1.0}}, "protocol.max_strain", "0 < value < 1"),
    ({"protocol": {"report_every": 0}}, "protocol.report_every", ">= 1"),
    ({"noise": {"symmetry_breaking": "none"}}, "noise.symmetry_breaking", "kick"),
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
    from mdwrinkle.model.openmm_system import get_platform

    with pytest.raises(ParameterError, match=r"protocol.platform: no OpenMM platform 'Warp'; available: .*CPU"):
        get_platform("Warp")


# ------------------------------------------------------------ cross-key checks
def test_delta_larger_than_max_strain_is_refused():
    with pytest.raises(ParameterError) as info:
        system_from_dict({"protocol": {"delta": 0.3, "max_strain": 0.2}})
    message = str(info.value)
    assert message.startswith("protocol.delta") and "protocol.max_strain" in message
    assert "0.3" in message and "0.2" in message and "\n" not in message
    # delta = max_strain is one step, and allowed
    assert system_from_dict({"protocol": {"delta": 0.2, "max_strain": 0.2}}).protocol.delta == 0.2


# ------------------------------------------------------------ the size limit
def test_a_huge_system_is_refused_before_any_allocation(monkeypatch):
    monkeypatch.delenv(MEMORY_LIMIT_VARIABLE, raising=False)
    with pytest.raises(ParameterError) as info:
        system_from_dict({"model": {"N": 10_000_000}})
    message = str(info.value)
    assert message.startswith("model.N: got 10000000") and MEMORY_LIMIT_VARIABLE in message
    assert "accepted: N <= " in message and "\n" not in message
    largest = int(message.split("accepted: N <= ")[1].split()[0])
    system_from_dict({"model": {"N": largest}})  # the stated bound is accepted ...
    with pytest.raises(ParameterError, match="model.N"):
        system_from_dict({"model": {"N": largest + 1}})  # ... and is the bound
    # the user raises the limit
    monkeypatch.setenv(MEMORY_LIMIT_VARIABLE, "1000")
    assert system_from_dict({"model": {"N": 10_000_000}}).model.N == 10_000_000
    monkeypatch.setenv(MEMORY_LIMIT_VARIABLE, "lots")
    with pytest.raises(ParameterError, match=MEMORY_LIMIT_VARIABLE):
        system_from_dict({})


def test_huge_system_is_refused_by_the_commands(tmp_path, monkeypatch, capsys):
    from mdwrinkle.cli import main

    monkeypatch.delenv(MEMORY_LIMIT_VARIABLE, raising=False)
    path = tmp_path / "huge.toml"
    path.write_text("[model]\nN = 10000000\n")
    for argv in (["stability", str(path)], ["run", str(path), "--out", str(tmp_path / "r")]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "model.N: got 10000000" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


MEASURE = """
import resource, sys
from mdwrinkle.model.geometry import initial_positions
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.protocols.quasistatic.relaxation import QuasiStaticRelaxer
from mdwrinkle.theory.stability import dispersion
m = ModelParameters(N=int(sys.argv[1]))
r = QuasiStaticRelaxer(m, initial_positions(m), a2=m.a2_0, tolerance=1e-3, max_residual=1e-2,
                       platform="CPU", max_iterations=0)
r.relax(m.a2_at(1e-4))
dispersion(m, 0.05)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


def test_memory_estimate_bounds_a_measured_peak():
    """Peak RSS of one OpenMM relaxation plus one mode-spectrum scan, N = 1e5, stays below the estimate.

    The estimate must refuse what cannot fit, so it has to be an upper bound
    of what the big allocations need (here without the spectra and frames a
    long run adds, which the estimate counts on top).
    """
    N = 100_000
    done = subprocess.run([sys.executable, "-c", MEASURE, str(N)], capture_output=True, text=True,
                          timeout=SAFETY_NET_S)
    assert done.returncode == 0, done.stderr
    peak = int(done.stdout.split()[-1])
    system = system_from_dict({"model": {"N": N}, "protocol": {"delta": 0.1, "max_strain": 0.2}})
    assert peak < estimated_memory_bytes(system)


def test_numpy_numbers_are_taken_as_plain_ones():
    import numpy as np

    from mdwrinkle.config.schema import system_from_dict

    system = system_from_dict({"model": {"N": np.int64(24), "J": np.float32(0.25)}})
    assert system.model.N == 24 and type(system.model.N) is int
    assert system.model.J == 0.25 and type(system.model.J) is float
    import pytest as _pytest
    from mdwrinkle.errors import ParameterError

    with _pytest.raises(ParameterError, match=r"model.N: expected int, got float 24.5"):
        system_from_dict({"model": {"N": np.float64(24.5)}})


@pytest.mark.parametrize("table, key, value, words", [
    ("noise", "seed", 2**31 - 1, "<= 2147483646"),
    ("protocol", "max_iterations", 10**11, "<= 2147483647"),
    ("model", "R0", 1e308, "<= 1e+08"),
    ("protocol", "delta", -1e-3, "0 <= value < 1"),
])
def test_values_beyond_what_openmm_or_a_step_count_takes_are_refused(tmp_path, capsys, table, key,
                                                                    value, words):
    """Scenarios 'seed = 2147483647', 'max_iterations = 1e11', 'R0 = 1e308 blames R1'."""
    path = system_file(tmp_path, merged(TINY, **{table: {key: value}}))
    status, _, err = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    line = one_line(err)
    assert status == 2 and f"{table}.{key}: got" in line and words in line, line


def test_the_largest_seed_runs(tmp_path):
    system = system_from_dict(merged(FINITE, noise={"seed": 2**31 - 2}))
    assert run_shrink(system, tmp_path / "run")["status"] == "completed"


@pytest.mark.parametrize("build, key", [
    (lambda: ModelParameters(N=3), "model.N"),
    (lambda: ProtocolParameters(delta=-1e-3), "protocol.delta"),
    (lambda: NoiseParameters(seed=2**31), "noise.seed"),
    (lambda: EventParameters(mode_gap=1.5), "events.mode_gap"),
    (lambda: ModelParameters(R0="15"), "model.R0"),
    (lambda: SystemParameters(model={"N": 16}), "model"),
])
def test_dataclasses_built_directly_are_validated(build, key):
    """Scenario 'ModelParameters(N=3) built directly in Python (no validation)'."""
    with pytest.raises(ParameterError) as info:
        build()
    assert str(info.value).startswith(key)


def test_max_iterations_as_a_float_is_refused():
    with pytest.raises(ParameterError, match="protocol.max_iterations: expected int"):
        ProtocolParameters(max_iterations=1e11)


def test_dataclasses_built_directly_store_typed_values():
    model = ModelParameters(N=np.int64(16), R0=3)
    assert type(model.N) is int and type(model.R0) is float


def test_a_utf8_bom_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + toml(TINY).encode())
    assert load_system(path).model.N == 16


def test_a_utf16_system_file_and_metrology_csv_are_named(tmp_path, capsys):
    """Scenario 'a UTF-16 metrology CSV' (traceback)."""
    csv = tmp_path / "data.csv"
    csv.write_text("R,h,wavelength\n1,2,3\n", encoding="utf-16")
    status, _, err = run_cli(["metrology", csv], capsys)
    assert status == 2 and "UTF-16" in one_line(err) and str(csv) in err
    path = tmp_path / "system.toml"
    path.write_text(toml(TINY), encoding="utf-16")
    with pytest.raises(ParameterError, match="encoded as UTF-16"):
        load_system(path)


def test_each_protocol_has_its_default_delta():
    from mdwrinkle.protocols.registry import get_protocol

    assert system_from_dict({}).protocol.delta == get_protocol("quasistatic").default_delta == 1e-5
    assert finite_rate_defaults().protocol.delta == get_protocol("finite_rate").default_delta
    assert finite_rate_defaults(delta=1e-5).protocol.delta == 1e-5
