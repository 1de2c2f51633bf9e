"""Staged output folders: a failed command leaves the old results byte-identical."""
import os

import pytest

from crane_twin.outputs import OutputError, check_target, staged_directory


def _snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_success_replaces_old_results_whole(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "old.txt").write_text("old")
    with staged_directory(target) as staging:
        assert staging.parent == tmp_path and staging != target
        (staging / "new.txt").write_text("new")
        assert (target / "old.txt").read_text() == "old"  # untouched while staging
    assert _snapshot(target) == {(target / "new.txt").relative_to(target): b"new"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging or backup left


@pytest.mark.parametrize("failure", [RuntimeError, KeyboardInterrupt])
def test_failure_leaves_old_results_byte_identical(tmp_path, failure):
    target = tmp_path / "out"
    (target / "logs").mkdir(parents=True)
    (target / "report.json").write_bytes(b'{"sv_rms": 0.15}')
    (target / "logs" / "a.log").write_bytes(b"\x00\x01")
    before = _snapshot(target)
    with pytest.raises(failure):
        with staged_directory(target) as staging:
            (staging / "report.json").write_text("half")
            raise failure()
    assert _snapshot(target) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_refuses_non_empty_target_without_overwrite(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "x").write_text("x")
    with pytest.raises(OutputError, match="--overwrite"):
        check_target(target, overwrite=False)
    assert check_target(tmp_path / "new", overwrite=False) == tmp_path / "new"


def test_file_as_target_and_read_only_parent(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="is a file"):
        check_target(tmp_path / "f")
    ro = tmp_path / "ro"
    (ro / "out").mkdir(parents=True)
    (ro / "out" / "report.json").write_text("old")
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):  # root ignores permission bits
            pytest.skip("running with CAP_DAC_OVERRIDE")
        with pytest.raises(OutputError, match="permission denied"):
            with staged_directory(ro / "out"):
                pass
    finally:
        ro.chmod(0o755)
    assert (ro / "out" / "report.json").read_text() == "old"
