"""Staged output folders: a failed command leaves the old results byte-identical."""
import os
from pathlib import Path

import pytest

from crane_twin.outputs import (
    OutputError,
    check_target,
    foreign_files,
    manifest_name,
    own_files,
    staged_directory,
)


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


def _user_folder(target):
    (target / "sub").mkdir(parents=True)
    (target / "thesis.txt").write_text("chapter 1")
    (target / "sub" / "data.csv").write_text("1,2\n")
    (target / "empty").mkdir()
    return _snapshot(target)


def test_refuses_a_folder_of_user_files_and_names_the_way_out(tmp_path):
    target = tmp_path / "mynotes"
    before = _user_folder(target)
    with pytest.raises(OutputError) as caught:
        check_target(target, "simulate")
    message = str(caught.value)
    assert str(target) in message and "--overwrite" in message and "\n" not in message
    assert "empty/" in message and "sub/" in message and "thesis.txt" in message
    with pytest.raises(OutputError), staged_directory(target, "simulate") as staging:
        (staging / "summary.json").write_text("{}")
    assert _snapshot(target) == before and (target / "empty").is_dir()
    assert check_target(tmp_path / "new", "simulate") == tmp_path / "new"


def test_overwrite_replaces_only_the_commands_own_files(tmp_path):
    target = tmp_path / "mynotes"
    before = _user_folder(target)
    with staged_directory(target, "simulate", overwrite=True) as staging:
        (staging / "summary.json").write_text("one")
        (staging / "timeseries.npz").write_text("one")
    with staged_directory(target, "simulate", overwrite=True) as staging:
        (staging / "summary.json").write_text("two")  # no timeseries.npz this time: the old one goes
    after = _snapshot(target)
    assert {k: v for k, v in after.items() if k in before} == before and (target / "empty").is_dir()
    assert (target / "summary.json").read_text() == "two" and not (target / "timeseries.npz").exists()
    assert own_files(target, "simulate") == {"summary.json", manifest_name("simulate")}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mynotes"]


def test_own_earlier_output_is_replaced_whole_without_overwrite(tmp_path):
    target = tmp_path / "out"
    for _ in range(2):
        with staged_directory(target, "analyze") as staging:
            (staging / "report.md").write_text("r")
            (staging / "plots").mkdir()
            (staging / "plots" / "a.png").write_bytes(b"png")
    assert foreign_files(target, "analyze") == []
    # another command's output is not analyze's own, though it holds a report.json
    with staged_directory(tmp_path / "sim", "simulate") as staging:
        (staging / "report.json").write_text("{}")
    assert foreign_files(tmp_path / "sim", "analyze") == [manifest_name("simulate"), "report.json"]
    # a folder written before manifests: recognised by the command's names
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "summary.json").write_text("{}")
    (legacy / "timeseries.npz").write_bytes(b"")
    assert foreign_files(legacy, "simulate") == []
    assert foreign_files(legacy, "run") == ["summary.json", "timeseries.npz"]


def test_out_dot_is_refused_when_it_holds_user_files_and_never_renamed(tmp_path, monkeypatch):
    work = tmp_path / "work"
    before = _user_folder(work)
    monkeypatch.chdir(work)
    with pytest.raises(OutputError, match="--overwrite"):
        check_target(".", "simulate")
    with staged_directory(".", "simulate", overwrite=True) as staging:
        (staging / "summary.json").write_text("{}")
    assert Path.cwd() == work and os.path.samefile(".", work)
    assert {k: v for k, v in _snapshot(work).items() if k in before} == before
    # an empty working folder: the output is moved in, the folder itself is not renamed
    empty = tmp_path / "empty_work"
    empty.mkdir()
    monkeypatch.chdir(empty)
    inode = empty.stat().st_ino
    with staged_directory(".", "simulate") as staging:
        (staging / "summary.json").write_text("{}")
    assert empty.stat().st_ino == inode and (empty / "summary.json").is_file()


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
