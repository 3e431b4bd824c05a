"""Output files (imageio): written whole or not at all, with the permissions a file opened for
writing gets (not the private 0600 of a temporary file), keeping a replaced file's permissions."""
import os
import stat

import numpy as np
import pytest

from cylinderlight import imageio

WRITERS = {
    "o.json": lambda p: imageio.write_json(p, {"a": 1}),
    "o.png": lambda p: imageio.write_png(p, np.zeros((4, 5, 3), np.uint8)),
    "o.exr": lambda p: imageio.write_exr(p, {"R": np.ones((4, 5), np.float32)}),
}


def mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_new_file_gets_the_umask_permissions(tmp_path, name):
    old = os.umask(0o027)
    try:
        WRITERS[name](str(tmp_path / name))
    finally:
        os.umask(old)
    assert mode(tmp_path / name) == 0o640
    assert os.listdir(tmp_path) == [name], "no temporary file is left behind"


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_replaced_file_keeps_its_permissions(tmp_path, name):
    target = tmp_path / name
    target.write_bytes(b"old")
    os.chmod(target, 0o604)
    WRITERS[name](str(target))
    assert mode(target) == 0o604
    assert target.read_bytes() != b"old"


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "o.json"
    target.write_text("old")
    with pytest.raises(ValueError):
        imageio.write_json(str(target), {"x": float("nan")})  # NaN is refused
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["o.json"]
