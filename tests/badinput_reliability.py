"""The cases of the reliability issue (issue 12) in the bad-input catalogue.

Appended to :data:`badinput_cases.CASES` (same :class:`~badinput_cases.Case`
contract). Most build their input with the catalogue's own writers; the few
that need a recording with waves (the force trace must meet a wave, a batch
must have rows in all_waves.csv) use :mod:`pipeline.synth`, since they are about
file names and outputs, not about the readers.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

import badinput_cases as bic

_LOCKS: list[int] = []     # flock-ed markers of "live" writers (the L3 case); closed after the run


def _wave_recording(folder: Path, name: str = "rec") -> Path:
    from pipeline import synth

    cfg = synth.SynthConfig(width=160, height=48, n_frames=60, pixel_size_m=2.8e-6,
                            frame_interval_s=2e-4, n_waves=1, wave_branch="+", seed=1)
    synth.write(cfg, folder, fmt="tiff", prefix=name)
    return folder / f"{name}.tif"


def _user_siblings(parent: Path) -> dict:
    parent.mkdir(parents=True, exist_ok=True)
    for name in ("results.old-2024", "results.old-2024-06-01", "results.tmp-1999-backup"):
        (parent / name / "raw").mkdir(parents=True)
        (parent / name / "chapter1.tex").write_text("\\chapter{Intro}\n", encoding="utf-8")
    return bic.snapshot(parent)


def _h1_siblings(root):
    inp, out = bic.dirs(root)
    p = bic.valid_stack(inp)
    before = _user_siblings(out.parent)

    def after(root_: Path) -> None:
        now = bic.snapshot(out.parent)
        lost = [k for k in before if k != "." and now.get(k) != before[k]]
        assert not lost, f"user folders beside --out were changed or removed: {lost}"
        assert (out / "summary.json").is_file()

    return bic.Prepared(bic.analyze_argv(p, out), [], out, after)


def _h2_summary_and_thesis(root):
    inp, out = bic.dirs(root)
    p = bic.valid_stack(inp)
    (out / "raw").mkdir(parents=True)
    (out / "summary.json").write_text('{"detwave": "0.1.0"}\n', encoding="utf-8")
    (out / "chapter1.tex").write_text("\\chapter{Intro}\n", encoding="utf-8")
    before = bic.snapshot(out.parent)

    def after(root_: Path) -> None:
        assert bic.snapshot(out.parent) == before, "a folder that is not a result was changed"

    return bic.Prepared(bic.analyze_argv(p, out, "--force"), ["results"], out, after)


def _l3_live_writer(root):
    """A temporary folder of a writer that is alive (its marker locked), e.g. in another container."""
    from pipeline import atomic

    inp, out = bic.dirs(root)
    p = bic.valid_stack(inp)
    token = "5" * 32
    live = out.parent / f"results.detwave-tmp-{token}"
    live.mkdir()
    (live / "waves.csv").write_text("wave_id\n", encoding="utf-8")
    marker = live / atomic.TMP_MARKER
    marker.write_text(json.dumps({"kind": "detwave temporary folder", "token": token}), encoding="utf-8")
    import fcntl

    fd = os.open(marker, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)      # another open file: the CLI's cleaner cannot take it
    _LOCKS.append(fd)

    def after(root_: Path) -> None:
        try:
            assert (live / "waves.csv").is_file(), "a live writer's temporary folder was removed"
        finally:
            os.close(_LOCKS.pop())

    return bic.Prepared(bic.analyze_argv(p, out), [], out, after)


def _sidecar_names_proc(root):
    inp, out = bic.dirs(root)
    folder = inp / "shipped_run"
    bic.write_sequence(folder, bic.strip_frames())
    bic.write_toml(folder / "recording.toml", {**bic.VALID_TOML, "shear_force_csv": "/proc/self/environ",
                                               "contact_area_mm2": 25.0})
    return bic.Prepared(bic.analyze_argv(folder, out), ["recording.toml", "shear_force_csv"], out)


def _config_dev_zero(root):
    inp, out = bic.dirs(root)
    p = bic.valid_stack(inp)
    return bic.Prepared(bic.analyze_argv(p, out, "--config", "/dev/zero"), ["/dev/zero"], out)


def _force_fifo(root):
    inp, out = bic.dirs(root)
    p = bic.valid_stack(inp)
    fifo = inp / "force.csv"
    os.mkfifo(fifo)
    return bic.Prepared(bic.analyze_argv(p, out, "--shear-force", os.fspath(fifo), "--contact-area-mm2", "25",
                                         "--shear-modulus-mpa", "0.6"), ["force.csv"], out)


def _force_long_line(root):
    inp, out = bic.dirs(root)
    p = bic.valid_stack(inp)
    csv = inp / "force.csv"
    csv.write_text("time_s,force_n\n0,1\n0.1," + "9" * 1_000_000 + "\n", encoding="utf-8")
    return bic.Prepared(bic.analyze_argv(p, out, "--shear-force", os.fspath(csv), "--contact-area-mm2", "25",
                                         "--shear-modulus-mpa", "0.6"), ["force.csv"], out)


def _toml_huge_value(root):
    inp, out = bic.dirs(root)
    p = bic.valid_stack(inp)
    cfg = inp / "big.toml"
    cfg.write_text('description = "' + "x" * (2 << 20) + '"\n', encoding="utf-8")
    return bic.Prepared(bic.analyze_argv(p, out, "--config", os.fspath(cfg)), ["big.toml"], out)


def _toml_huge_key(root):
    inp, out = bic.dirs(root)
    p = bic.valid_stack(inp)
    cfg = inp / "key.toml"
    cfg.write_text("k" * 500_000 + " = 1\n", encoding="utf-8")
    return bic.Prepared(bic.analyze_argv(p, out, "--config", os.fspath(cfg)), ["key.toml"], out)


def _toml_deep(root):
    inp, out = bic.dirs(root)
    p = bic.valid_stack(inp)
    cfg = inp / "deep.toml"
    cfg.write_text("pixel_size_um = " + "[" * 100_000 + "]" * 100_000 + "\n", encoding="utf-8")
    return bic.Prepared(bic.analyze_argv(p, out, "--config", os.fspath(cfg)), ["deep.toml"], out)


def _escape_in_path(root):
    inp, out = bic.dirs(root)
    p = inp / "run\n\x1b[2J\x1b]0;owned\x07.tif"
    return bic.Prepared(bic.analyze_argv(p, out), ["run\\n\\x1b[2J"], out)


def _flag_value(flag: str, value: str):
    def build(root):
        inp, out = bic.dirs(root)
        p = bic.valid_stack(inp)
        argv = bic.analyze_argv(p, out, meta=False) + ["--pixel-size-um", "2.8", "--frame-interval-ms", "0.2"]
        if flag != "--v0-mm-s":
            argv += ["--v0-mm-s", "0.5"]
        return bic.Prepared(argv + [flag, value], [flag], out)
    return build


def _overlong_out(root):
    inp, _ = bic.dirs(root)
    p = bic.valid_stack(inp)
    out = root / "out_parent" / ("r" * 240)
    return bic.Prepared(bic.analyze_argv(p, out), ["r" * 40], out)


def _force_units(header: str, scale: float, forward: bool = True):
    """A shear-force CSV with units/columns the old reader misread; the wave's trace must be read in SI."""
    def build(root):
        inp, out = bic.dirs(root)
        rec = _wave_recording(inp / "run")
        t = np.arange(0.0, 0.012, 2e-4)
        rows = [(f"{a / scale:.9g}", "0.015") if forward else ("0.015", f"{a / scale:.9g}") for a in t]
        csv = inp / "run" / "force.csv"
        csv.write_text(header + "\n" + "".join(",".join(r) + "\n" for r in rows), encoding="utf-8")
        argv = ["analyze", os.fspath(rec), "--out", os.fspath(out), *bic.COMMON_FLAGS, "--shear-force",
                os.fspath(csv), "--contact-area-mm2", "25", "--shear-modulus-mpa", "0.6"]

        def after(root_: Path) -> None:
            s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
            last = s["force_trace"]["t_last_s"]
            # the trace spans 0 .. 11.8 ms in SI whatever the file's unit (1e-9 s: the CSV's 9 digits)
            assert abs(last - t[-1]) < 1e-9, f"t_last_s = {last}, expected {t[-1]}"
        return bic.Prepared(argv, [], out, after)
    return build


def _force_never_overlaps(root):
    inp, out = bic.dirs(root)
    rec = _wave_recording(inp / "run")
    csv = inp / "run" / "force.csv"
    csv.write_text("time_s,force_n\n" + "".join(f"{100 + k * 0.01:.4f},0.015\n" for k in range(50)),
                   encoding="utf-8")
    argv = ["analyze", os.fspath(rec), "--out", os.fspath(out), *bic.COMMON_FLAGS, "--shear-force",
            os.fspath(csv), "--contact-area-mm2", "25", "--shear-modulus-mpa", "0.6"]

    def after(root_: Path) -> None:
        s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        assert any("never overlaps" in w for w in s["warnings"]), s["warnings"]
    return bic.Prepared(argv, [], out, after)


def _latin1_names(root):
    inp, _ = bic.dirs(root)
    folder = os.fsencode(inp) + b"/J\xe4nner"
    os.mkdir(folder)
    rec = bic.valid_stack(Path(os.fsdecode(folder)), "rec.tif")
    out = Path(os.fsdecode(os.fsencode(root) + b"/out_parent/Ergebnis \xe4"))

    def after(root_: Path) -> None:
        s = json.loads((out / "summary.json").read_bytes().decode("utf-8"))
        assert os.fsencode(s["recording"]["path"]) == os.fsencode(rec), "the path is not the same bytes"

    return bic.Prepared(bic.analyze_argv(rec, out), [], out, after)


def _batch_names(root):
    inp, out = bic.dirs(root)
    import shutil

    src = _wave_recording(inp / "src")
    d = inp / "names"
    d.mkdir()
    shutil.copy(src.parent / "recording.toml", d / "recording.toml")
    names = ["all_waves.csv.tif", '=HYPERLINK("http:__x","y").tif']
    for n in names:
        shutil.copy(src, d / n)
    argv = ["batch", *(os.fspath(d / n) for n in names), "--out", os.fspath(out), "--n-workers", "1", "--quiet"]

    def after(root_: Path) -> None:
        import pandas as pd

        cells = set(pd.read_csv(out / "all_waves.csv")["recording"])
        assert cells == {"all_waves.csv-2", '\'=HYPERLINK("http:__x","y")'}, cells
    return bic.Prepared(argv, [], out, after)


def _low_address_space(root):
    inp, out = bic.dirs(root)
    return bic.Prepared(bic.analyze_argv(bic.valid_stack(inp), out), ["ulimit -v"], out)


Case = bic.Case
RELIABILITY_CASES = [
    Case("rel-h1-user-siblings-survive", "folders named results.old-2024, results.tmp-1999-backup beside --out "
         "survive a run (exit 0)", _h1_siblings, expected_exit=0, issue="reliability",
         input_label="`results.old-2024/`, `results.old-2024-06-01/`, `results.tmp-1999-backup/` beside "
                     "`--out results` (H1)"),
    Case("rel-h2-force-summary-not-marker", "--force over a folder holding summary.json, chapter1.tex, raw/",
         _h2_summary_and_thesis, fragment=r"not a detwave result.*chapter1\.tex.*\.detwave-result",
         issue="reliability", errors=("OutputError",),
         input_label="`--out thesis/ --force` holding `summary.json`, `chapter1.tex`, `raw/` (H2)"),
    Case("rel-l3-live-writer-survives", "a live writer's temporary folder (its lock held) is not removed",
         _l3_live_writer, expected_exit=0, issue="reliability",
         input_label="`results.detwave-tmp-…/` of a live writer (lock held) beside `--out` (L3)"),
    Case("rel-m1-sidecar-names-proc", "a shipped recording.toml with shear_force_csv = /proc/self/environ",
         _sidecar_names_proc, fragment=r"outside the folder", forbid=r"PATH=|HOME=", issue="reliability",
         errors=("ConfigError",),
         input_label='sidecar `shear_force_csv = "/proc/self/environ"` (M1)'),
    Case("rel-m3-config-dev-zero", "--config /dev/zero", _config_dev_zero, fragment=r"pseudo-file",
         issue="reliability", errors=("ConfigError",), input_label="`--config /dev/zero` (M3)"),
    Case("rel-m3-force-fifo", "--shear-force naming a FIFO", _force_fifo, fragment=r"FIFO.*regular files",
         issue="reliability", errors=("ConfigError",), input_label="`--shear-force force.csv` a FIFO (M3)"),
    Case("rel-m3-force-long-line", "--shear-force with a 1 MB line", _force_long_line,
         fragment=r"line 3 has 1000004 characters, more than the 10000", issue="reliability",
         errors=("ConfigError",), input_label="`--shear-force` CSV with one 1 MB line (M3, L7)"),
    Case("rel-l7-toml-huge-value", "--config with a 2 MB value", _toml_huge_value,
         fragment=r"more than the 1 MiB", issue="reliability", errors=("ConfigError",),
         input_label="`--config` TOML of 2 MB (L7)"),
    Case("rel-l7-toml-huge-key", "--config with a 500 kB key", _toml_huge_key,
         fragment=r"unknown key 'k+…\(500000 characters\)…k+'", issue="reliability", errors=("ConfigError",),
         input_label="`--config` TOML with a 500 kB key (L7)"),
    Case("rel-l1-toml-deep", "--config nesting 100 000 arrays", _toml_deep, fragment=r"nest too deeply",
         issue="reliability", errors=("ConfigError",), input_label="`--config` TOML nested 100 000 deep (L1)"),
    Case("rel-l6-escape-in-path", "a recording path with a newline and terminal escapes", _escape_in_path,
         fragment=r"run\\n\\x1b\[2J\\x1b\]0;owned\\x07\.tif: ", issue="reliability",
         errors=("RecordingError",), input_label="`analyze $'run\\n\\e[2J\\e]0;owned\\a.tif'` (L6)"),
    Case("rel-l8-v0-minus-1e3", "--v0-mm-s -1e3", _flag_value("--v0-mm-s", "-1e3"),
         fragment=r"--v0-mm-s: must be positive, not -1000", issue="reliability",
         errors=("ParameterError",), input_label="`--v0-mm-s -1e3` (L8)"),
    Case("rel-l8-nu-minus-inf", "--nu -inf", _flag_value("--nu", "-inf"),
         fragment=r"--nu: must be a finite number, not -inf", issue="reliability",
         errors=("ParameterError",), input_label="`--nu -inf` (L8)"),
    Case("rel-l1-v0-tiny", "--v0-mm-s 1e-300 (the theory's V0/c underflows)", _flag_value("--v0-mm-s", "1e-300"),
         fragment=r"must be at least 1e-06", issue="reliability", errors=("ParameterError",),
         input_label="`--v0-mm-s 1e-300` (L1)"),
    Case("rel-l1-overlong-out", "an --out name of 240 bytes (its temporary sibling exceeds NAME_MAX)",
         _overlong_out, fragment=r"too long for the file system", issue="reliability",
         errors=("OutputError",), input_label="`--out rrr…r` (240 bytes) (L1)"),
    Case("rel-m2-force-hours", "force CSV time_h,force_n: hours, not seconds",
         _force_units("time_h,force_n", 3600.0), expected_exit=0, issue="reliability",
         input_label="`--shear-force` with header `time_h,force_n` (M2)"),
    Case("rel-m2-force-swapped", "force CSV force_n,time_s: columns read by name",
         _force_units("force_n,time_s", 1.0, forward=False), expected_exit=0, issue="reliability",
         input_label="`--shear-force` with header `force_n,time_s` (M2)"),
    Case("rel-m2-force-unknown-unit", "force CSV time_fortnight: refused naming the unit",
         bic.force_csv("time_fortnight,force_n\n0,1\n1,1\n2,1\n"),
         fragment=r"unknown time unit 'fortnight'", issue="reliability", errors=("ConfigError",),
         input_label="`--shear-force` with header `time_fortnight,force_n` (M2)"),
    Case("rel-l2-force-never-overlaps", "a force trace at t = 100 s beside a wave at 0..12 ms: warned",
         _force_never_overlaps, expected_exit=0, issue="reliability",
         stderr_fragment=r"never overlaps the waves",
         input_label="`--shear-force` trace at t = 100–100.5 s, wave at t < 12 ms (L2, warning)"),
    Case("rel-m5-latin1-names", "Latin-1 file names (byte 0xE4, not UTF-8)", _latin1_names, expected_exit=0,
         issue="reliability", input_label="`J\\xe4nner/rec.tif` (Latin-1) `--out 'Ergebnis \\xe4'` (M5)"),
    Case("rel-l4-l5-batch-names", "batch of all_waves.csv.tif and =HYPERLINK(...).tif", _batch_names,
         expected_exit=0, issue="reliability",
         input_label="`batch all_waves.csv.tif '=HYPERLINK(…).tif'` (L4, L5)"),
    Case("rel-m8-low-address-space", "ulimit -v 550 MB (scipy's OpenBLAS used to hang)", _low_address_space,
         fragment=r"ulimit -v: the address-space limit is 550 MiB; detwave needs at least", issue="reliability",
         errors=("ResourceError",), rlimit_as_mib=550, input_label="`ulimit -v 563200; detwave analyze …` (M8)"),
]
