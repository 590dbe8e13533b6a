"""Run folders (jaxdipole/_io.py): one configuration per folder, atomic files, no item twice."""

import json

import numpy as np
import pytest

from jaxdipole._io import indices_on_disk, write_atomic, write_manifest, write_text_atomic
from jaxdipole.errors import RunStateError


def test_manifest_refuses_another_configuration_and_names_the_keys(tmp_path):
    path = tmp_path / "run" / "config.json"
    res = ("chunk_*.npz",)
    write_manifest(path, {"seed": 0, "n": 10, "chunk": 5}, results=res)
    (path.parent / "chunk_0.npz").write_bytes(b"a result")
    write_manifest(
        path, {"seed": 0, "n": 20, "chunk": 7}, ignore=("n", "chunk"), results=res
    )  # ignored keys may change
    assert json.loads(path.read_text()) == {"seed": 0, "n": 20, "chunk": 7}
    with pytest.raises(RunStateError, match=r"different settings \(seed: 0 on disk, 1 now\)"):
        write_manifest(
            path,
            {"seed": 1, "n": 20, "chunk": 7},
            ignore=("n", "chunk"),
            what="test run",
            results=res,
        )
    with pytest.raises(RunStateError, match="extra: None on disk, 3 now"):
        write_manifest(path, {"seed": 0, "n": 20, "chunk": 7, "extra": 3}, results=res)
    path.write_text("{not json")
    with pytest.raises(RunStateError, match="unreadable run manifest"):
        write_manifest(path, {"seed": 0}, results=res)


def test_a_manifest_binds_its_folder_only_while_results_lie_beside_it(tmp_path):
    """A run refused before its first result leaves a manifest that binds nothing (the
    corrected command runs); results without their manifest are refused, not reused."""
    path = tmp_path / "run" / "config.json"
    res = ("bins/*.npz",)
    write_manifest(path, {"seed": 0}, results=res)  # ... and the run was refused here
    write_manifest(path, {"seed": 1}, results=res)
    assert json.loads(path.read_text()) == {"seed": 1}
    (path.parent / "bins").mkdir()
    (path.parent / "bins" / ".partial_bin_00.npz").write_bytes(b"")  # a write in flight
    write_manifest(path, {"seed": 2}, results=res)
    (path.parent / "bins" / "bin_00.npz").write_bytes(b"a result")
    with pytest.raises(RunStateError, match="different settings"):
        write_manifest(path, {"seed": 3}, results=res)
    path.unlink()
    with pytest.raises(
        RunStateError, match=r"holds results of a run \(.*bin_00.npz\) but no config.json"
    ):
        write_manifest(path, {"seed": 2}, results=res)
    assert not path.exists()


def test_atomic_writes_leave_no_partial_file_and_duplicates_are_refused(tmp_path):
    write_atomic(tmp_path / "a_0.npz", {"index": np.arange(3)})
    write_text_atomic(tmp_path / "t.txt", "hello")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_0.npz", "t.txt"]
    assert indices_on_disk(tmp_path, "a_*.npz", "index", "items") == {0, 1, 2}
    write_atomic(tmp_path / "a_1.npz", {"index": np.arange(2, 5)})
    with pytest.raises(RunStateError, match=r"items \[2\] also in another chunk file"):
        indices_on_disk(tmp_path, "a_*.npz", "index", "items")


@pytest.mark.parametrize("damage", ["empty", "truncated", "garbage", "missing key"])
def test_an_unreadable_chunk_is_named_with_its_repair(tmp_path, damage):
    from jaxdipole._io import indices_on_disk, read_chunk, write_atomic

    good = tmp_path / "real_000000_000001.npz"
    write_atomic(good, {"index": np.array([0, 1]), "x": np.ones(2)})
    path = tmp_path / "real_000002_000003.npz"
    write_atomic(path, {"index": np.array([2, 3]), "x": np.ones(2)})
    raw = path.read_bytes()
    if damage == "empty":
        path.write_bytes(b"")
    elif damage == "truncated":
        path.write_bytes(raw[: len(raw) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x00not a zip" * 10)
    else:
        write_atomic(path, {"other": np.ones(2)})
    with pytest.raises(RunStateError, match=f"{path.name}.*rm {path}.*recomputes"):
        indices_on_disk(tmp_path, "real_*.npz", "index", "realisations")
    assert read_chunk(good, ("index",), "realisations")["index"].tolist() == [0, 1]
