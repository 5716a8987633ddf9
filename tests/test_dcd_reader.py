"""The trajectory read without mdtraj (mdwrinkle.runner.untrusted.parse_dcd): the same
frames as mdtraj's reader, with and without a unit cell, in either byte order, and a
damaged file refused in one line."""

import numpy as np
import pytest

from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.files import dcd_file
from mdwrinkle.runner.untrusted import parse_dcd, read_dcd_frames


def frames(count=5, atoms=7, seed=0):
    return np.random.default_rng(seed).normal(scale=30.0, size=(count, atoms, 3)).astype(np.float32)


def test_a_runs_trajectory_reads_as_mdtraj_reads_it(tiny_run):
    path = tiny_run / "trajectory.dcd"
    with dcd_file(path, "r") as handle:
        expected = handle.read()[0]
    got = read_dcd_frames(path)
    assert got.dtype == np.float32 and got.shape == expected.shape and len(got) > 2
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("cell", [False, True])
def test_frames_with_and_without_a_unit_cell(tmp_path, cell):
    xyz = frames()
    path = tmp_path / "x.dcd"
    with dcd_file(path, "w") as handle:
        if cell:
            handle.write(xyz, cell_lengths=np.full((len(xyz), 3), 50.0), cell_angles=np.full((len(xyz), 3), 90.0))
        else:
            handle.write(xyz)
    with dcd_file(path, "r") as handle:
        expected = handle.read()[0]
    np.testing.assert_array_equal(read_dcd_frames(path), expected)
    np.testing.assert_array_equal(expected, xyz)


def swapped(data: bytes) -> bytes:
    """A DCD of unit cell-less frames written in the other byte order (every field is 4 bytes)."""
    words = np.frombuffer(data, np.uint32).byteswap()
    out = bytearray(words.tobytes())
    start = 4  # "CORD" is text, not a number: kept as it was
    out[start:start + 4] = data[start:start + 4]
    title = 92 + 8
    out[title:title + 160] = data[title:title + 160]
    return bytes(out)


def test_either_byte_order(tmp_path):
    xyz = frames()
    path = tmp_path / "x.dcd"
    with dcd_file(path, "w") as handle:
        handle.write(xyz)
    data = path.read_bytes()
    np.testing.assert_array_equal(parse_dcd(swapped(data)), xyz)


@pytest.mark.parametrize("damage, words", [
    (lambda d: d[:-3], "cut short"),
    (lambda d: d[:90], "not framed"),
    (lambda d: b"\0" * 4 + d[4:], "no DCD header"),
    (lambda d: d[:4] + b"XXXX" + d[8:], "not b'CORD'"),
    (lambda d: d[:-4] + b"\1\0\0\0", "not framed by its length"),
])
def test_a_damaged_trajectory_is_one_line(tmp_path, damage, words):
    path = tmp_path / "x.dcd"
    with dcd_file(path, "w") as handle:
        handle.write(frames())
    path.write_bytes(damage(path.read_bytes()))
    with pytest.raises(ParameterError, match="unreadable DCD") as info:
        read_dcd_frames(path)
    assert words in str(info.value) and "\n" not in str(info.value)
