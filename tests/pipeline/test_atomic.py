"""pipeline.atomic removes or replaces only what detwave made (issue 12: H1, H2, L3).

H1: user folders named like the old temporary patterns (``results.old-2024``,
``results.tmp-1999-backup``...) beside ``--out`` survive a plain run.
H2: ``--force`` replaces only a folder holding a ``.detwave-result`` marker that
agrees with its summary, never one that merely holds a file named summary.json.
L3: a temporary folder whose writer is alive, in this or another PID namespace,
is never removed; one whose writer was SIGKILLed is removed by the next run.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline import atomic
from pipeline.errors import OutputError

REPO = Path(__file__).resolve().parents[2]

# the names the old pattern-based cleanup deleted (any <out>.old-<digits>… / <out>.tmp-<digits>…
# whose number was not a live PID), and names of the new pattern that detwave did not make
USER_FOLDERS = ["results.old-2024", "results.old-2024-06-01", "results.old-2024-06",
                "results.tmp-1999-backup", "results.tmp-99999999", "results.old-1",
                "results.detwave-tmp-" + "0" * 32,           # the new pattern, no marker
                "results.detwave-tmp-" + "1" * 32]           # the new pattern, a marker of another token


def _user_tree(parent: Path) -> dict:
    made = {}
    for name in USER_FOLDERS:
        folder = parent / name
        (folder / "raw").mkdir(parents=True)
        (folder / "chapter1.tex").write_text(f"\\chapter{{{name}}}\n", encoding="utf-8")
        (folder / "raw" / "data.bin").write_bytes(b"\x00\x01" * 100)
        made[name] = folder
    # a forged temporary marker naming a different token: still not ours
    (made[USER_FOLDERS[-1]] / atomic.TMP_MARKER).write_text(
        json.dumps({"kind": "detwave temporary folder", "token": "2" * 32}), encoding="utf-8")
    return made


def _snapshot(folder: Path) -> dict:
    return {os.fspath(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def test_user_folders_with_the_old_patterns_survive(tmp_path: Path) -> None:
    _user_tree(tmp_path)
    before = _snapshot(tmp_path)
    with atomic.atomic_folder(tmp_path / "results") as tmp:
        (tmp / "summary.json").write_text("{}\n", encoding="utf-8")
    after = _snapshot(tmp_path)
    for key, value in before.items():
        assert after.get(key, "MISSING") == value, f"{key} was changed or removed"
    # the new result is there, with its marker and without the temporary one
    assert (tmp_path / "results" / atomic.RESULT_MARKER).is_file()
    assert not (tmp_path / "results" / atomic.TMP_MARKER).exists()
    # a second run with --force replaces the result and still leaves the user folders alone
    with atomic.atomic_folder(tmp_path / "results", force=True) as tmp:
        (tmp / "summary.json").write_text('{"second": 1}\n', encoding="utf-8")
    assert json.loads((tmp_path / "results" / "summary.json").read_text()) == {"second": 1}
    after = _snapshot(tmp_path)
    assert all(after.get(k, "MISSING") == v for k, v in before.items())


def test_cli_run_leaves_user_folders_beside_out(tmp_path: Path, monkeypatch) -> None:
    """The command of the issue: ``mkdir results.old-2024-06; detwave analyze rec --out results``."""
    import numpy as np
    import tifffile

    sys.path.insert(0, str(REPO / "tests"))
    import _fake_measurement as fm
    import pipeline.analysis as job
    from pipeline.cli import main

    monkeypatch.setattr(job, "run_measurement", lambda rec, **kw: fm.make())
    rec = tmp_path / "data" / "rec.tif"
    rec.parent.mkdir()
    tifffile.imwrite(rec, (np.random.default_rng(0).random((20, 48, 96)) * 4000).astype(np.uint16))
    parent = tmp_path / "out"
    parent.mkdir()
    _user_tree(parent)
    before = _snapshot(parent)
    argv = ["analyze", str(rec), "--out", str(parent / "results"), "--pixel-size-um", "2.8",
            "--frame-interval-ms", "0.2", "--v0-mm-s", "0.5", "--quiet", "--workers", "1"]
    assert main(argv) == 0
    assert main(argv + ["--force"]) == 0
    after = _snapshot(parent)
    assert all(after.get(k, "MISSING") == v for k, v in before.items())
    assert sorted(p.name for p in parent.iterdir()) == sorted(USER_FOLDERS + ["results"])


@pytest.mark.parametrize("contents", ["summary_and_thesis", "summary_only", "batch_summary"])
def test_force_refuses_a_folder_that_merely_holds_a_summary(tmp_path: Path, contents: str) -> None:
    out = tmp_path / "results"
    (out / "raw").mkdir(parents=True)
    name = "batch_summary.json" if contents == "batch_summary" else "summary.json"
    (out / name).write_text('{"detwave": "0.1.0"}\n', encoding="utf-8")
    if contents == "summary_and_thesis":
        (out / "chapter1.tex").write_text("\\chapter{Intro}\n", encoding="utf-8")
    before = _snapshot(out)
    with pytest.raises(OutputError) as info:
        with atomic.atomic_folder(out, force=True) as tmp:
            (tmp / "summary.json").write_text("{}\n", encoding="utf-8")
    message = str(info.value)
    assert "not a detwave result" in message and ".detwave-result" in message
    assert name in message and "raw/" in message           # says what was found
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]   # no temporary folder left


def test_force_refuses_a_result_whose_summary_was_edited_or_marker_forged(tmp_path: Path) -> None:
    out = tmp_path / "results"
    with atomic.atomic_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"n": 1}\n', encoding="utf-8")
    assert atomic.result_marker_problem(out) is None
    (out / "summary.json").write_text('{"n": 2, "my notes": "keep"}\n', encoding="utf-8")
    with pytest.raises(OutputError, match="was changed after detwave wrote it"):
        atomic.check_output_target(out, force=True)
    # a hand-written marker that does not name the summary's hash is refused too
    forged = tmp_path / "forged"
    forged.mkdir()
    (forged / "summary.json").write_text("{}\n", encoding="utf-8")
    (forged / atomic.RESULT_MARKER).write_text(json.dumps(
        {"kind": "detwave result", "id": "x", "files": {"summary.json": "0" * 64}}), encoding="utf-8")
    with pytest.raises(OutputError, match="was changed"):
        atomic.check_output_target(forged, force=True)
    # an empty folder may be replaced (nothing can be lost)
    (tmp_path / "empty").mkdir()
    assert atomic.check_output_target(tmp_path / "empty", force=True) == tmp_path / "empty"


_WRITER = """
import sys, time
sys.path.insert(0, {repo!r})
from pipeline import atomic
with atomic.atomic_folder({out!r}) as tmp:
    (tmp / "summary.json").write_text("{{}}\\n")
    print(tmp.name, flush=True)
    {action}
"""


def _writer(out: Path, action: str, namespace: bool) -> subprocess.Popen:
    code = _WRITER.format(repo=str(REPO), out=str(out), action=action)
    cmd = [sys.executable, "-c", code]
    if namespace:
        cmd = ["unshare", "--pid", "--fork", "--kill-child", *cmd]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _can_unshare() -> bool:
    if shutil.which("unshare") is None:
        return False
    return subprocess.run(["unshare", "--pid", "--fork", "--kill-child", "true"], capture_output=True).returncode == 0


def test_live_writer_in_another_pid_namespace_keeps_its_temporary_folder(tmp_path: Path) -> None:
    """L3: a second writer must not delete a live run's temporary folder. The first writer runs
    in its own PID namespace where unshare is allowed (its PID there means nothing here: the old
    PID check took it for dead); elsewhere an ordinary child shows the same lock at work."""
    out = tmp_path / "results"
    proc = _writer(out, "time.sleep(30)", namespace=_can_unshare())
    try:
        name = proc.stdout.readline().strip()
        assert name.startswith("results.detwave-tmp-"), proc.stderr.read()
        live = tmp_path / name
        assert live.is_dir()
        with atomic.atomic_folder(out) as tmp:        # the second writer
            (tmp / "summary.json").write_text("{}\n", encoding="utf-8")
        assert live.is_dir() and (live / "summary.json").is_file(), "a live run's folder was removed"
        assert atomic.remove_abandoned_siblings(out) == []
    finally:
        proc.kill()
        proc.wait(timeout=30)
    # the writer is gone now (its lock with it, once the kernel has reaped the namespace's
    # process, a moment after unshare itself): the next run removes what it left behind
    deadline = time.monotonic() + 10
    removed = atomic.remove_abandoned_siblings(out)
    while not removed and time.monotonic() < deadline:
        time.sleep(0.05)
        removed = atomic.remove_abandoned_siblings(out)
    assert removed == [live] and not live.exists()


def test_killed_writer_leftover_is_removed_by_the_next_run(tmp_path: Path) -> None:
    out = tmp_path / "results"
    proc = _writer(out, "import os, signal; os.kill(os.getpid(), signal.SIGKILL)", namespace=False)
    name = proc.stdout.readline().strip()
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    left = tmp_path / name
    assert left.is_dir() and (left / atomic.TMP_MARKER).is_file()
    with atomic.atomic_folder(out) as tmp:
        (tmp / "summary.json").write_text("{}\n", encoding="utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_two_rename_fallback_killed_between_puts_the_previous_result_back(tmp_path: Path,
                                                                          monkeypatch) -> None:
    """Where renameat2 is missing the previous result waits inside the temporary folder; a kill
    between the two renames (simulated: the second rename fails hard) loses nothing."""
    out = tmp_path / "results"
    with atomic.atomic_folder(out) as tmp:
        (tmp / "summary.json").write_text('{"v": 1}\n', encoding="utf-8")
    monkeypatch.setattr(atomic, "_exchange", lambda a, b: False)
    real_rename = os.rename

    def rename(src, dst):
        if Path(src).name.startswith("results.detwave-tmp-") and Path(dst) == out:
            raise KeyboardInterrupt     # stands for the kill (the finally blocks do run here)
        return real_rename(src, dst)

    monkeypatch.setattr(os, "rename", rename)
    monkeypatch.setattr(atomic.shutil, "rmtree", lambda *a, **k: None)   # a SIGKILL removes nothing
    with pytest.raises(KeyboardInterrupt):
        with atomic.atomic_folder(out, force=True) as tmp:
            (tmp / "summary.json").write_text('{"v": 2}\n', encoding="utf-8")
    monkeypatch.undo()
    assert not out.exists()                     # the moment between the renames
    atomic.remove_abandoned_siblings(out)
    assert json.loads((out / "summary.json").read_text()) == {"v": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_overlong_out_name_is_named(tmp_path: Path) -> None:
    out = tmp_path / ("r" * 240)                # fits NAME_MAX (255), its temporary sibling does not
    with pytest.raises(OutputError, match="too long for the file system"):
        with atomic.atomic_folder(out):
            pass
    assert list(tmp_path.iterdir()) == []


def test_folder_killed_before_its_marker_is_removed_only_if_empty(tmp_path: Path) -> None:
    """A SIGKILL between the mkdir and the marker leaves an empty temporary folder: removed (it
    holds nothing); the same name holding anything else is never touched."""
    empty = tmp_path / ("results.detwave-tmp-" + "a" * 32)
    empty.mkdir()
    partial_only = tmp_path / ("results.detwave-tmp-" + "b" * 32)
    partial_only.mkdir()
    (partial_only / (atomic.TMP_MARKER + ".partial")).write_text("", encoding="utf-8")
    full = tmp_path / ("results.detwave-tmp-" + "c" * 32)
    full.mkdir()
    (full / "notes.txt").write_text("mine\n", encoding="utf-8")
    removed = atomic.remove_abandoned_siblings(tmp_path / "results")
    assert sorted(removed) == [empty, partial_only]
    assert (full / "notes.txt").read_text() == "mine\n"
