"""The bad-input catalogue of ``detwave analyze``, as data.

Each :class:`Case` says how to build one bad input in an empty temporary
folder, which command to run on it, and what the user must see: the exit
status (2 for bad input), a regular expression the one-line message must match
(case-insensitive) and the names (file, folder or flag) of which at least one
must appear in the message. The same list drives ``tests/pipeline/cli/test_bad_inputs.py``
and ``scripts/badinputs.py`` (which prints the actual messages, and with
``--markdown`` writes ``docs/errors.md``).

Layout of a case's temporary folder ``root``::

    root/in/...        the user's data (must be left untouched)
    root/out_parent/   where the result folder goes (``--out root/out_parent/results``)

The writers here produce frames independently of :mod:`pipeline` (tifffile for
TIFF, a byte-level writer for PCO ``.b16``), so the readers are tested against
files they did not write themselves.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import tifffile

# Physical metadata passed on the command line to every case that is not about
# metadata, so that a case fails for the reason it is about and no other.
META_FLAGS = ["--pixel-size-um", "2.8", "--frame-interval-ms", "0.2", "--v0-mm-s", "0.5"]
COMMON_FLAGS = ["--quiet", "--workers", "1"]


# --------------------------------------------------------------------------
# independent writers
# --------------------------------------------------------------------------

def strip_frames(n: int = 12, h: int = 48, w: int = 128, *, vertical: bool = False,
                 background: float = 300.0, contact: float = 2600.0, noise: float = 25.0,
                 strip: bool = True, seed: int = 0, dtype=np.uint16) -> np.ndarray:
    """Frames of a still contact: a light strip along x on a dark background (12-bit data).

    Nothing moves, so a correct analysis finds the strip and no wave. A fixed
    material texture (speckle) is added so that the frames look like a camera's.
    ``vertical=True`` turns the strip along y (the image rows), ``strip=False``
    gives a uniform grey field (no contact anywhere).
    """
    rng = np.random.default_rng(seed)
    y = np.arange(h)[:, None]
    if strip:
        lo, hi = 0.35 * h, 0.65 * h
        profile = 1.0 / (1.0 + np.exp(-(y - lo) / 1.2)) - 1.0 / (1.0 + np.exp(-(y - hi) / 1.2))
        base = background + (contact - background) * profile * np.ones((1, w))
    else:
        base = np.full((h, w), 0.5 * (background + contact))
    texture = 1.0 + 0.06 * rng.standard_normal((h, w))
    frames = base[None] * texture[None] + noise * rng.standard_normal((n, h, w))
    if vertical:
        frames = np.ascontiguousarray(np.transpose(frames, (0, 2, 1)))
    frames = np.clip(np.rint(frames), 0, 4095)
    return frames.astype(dtype)


def write_tiff_stack(path: Path, frames: np.ndarray, **kwargs) -> Path:
    """One multi-page TIFF (one page per frame), written by tifffile."""
    path.parent.mkdir(parents=True, exist_ok=True)
    # without an explicit photometric, tifffile takes a 3- or 4-frame stack for planar RGB
    kwargs.setdefault("photometric", "minisblack")
    tifffile.imwrite(path, frames, **kwargs)
    return path


def write_sequence(folder: Path, frames: Sequence[np.ndarray], stem: str = "rec_",
                   start: int = 1, digits: int = 6) -> list[Path]:
    """CamWare-style numbered single-frame TIFFs ``rec_000001.tif`` ..."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, frame in enumerate(frames):
        p = folder / f"{stem}{start + k:0{digits}d}.tif"
        tifffile.imwrite(p, frame, photometric="rgb" if frame.ndim == 3 else "minisblack")
        paths.append(p)
    return paths


def bcd(value: int) -> int:
    """Two decimal digits as one BCD byte (PCO timestamps)."""
    return ((value // 10) << 4) | (value % 10)


def timestamp_pixels(counter: int, t_us: int, year: int = 2026, month: int = 12,
                     day: int = 13) -> list[int]:
    """The 14 PCO binary-timestamp pixels (two BCD digits in each low byte)."""
    c = f"{counter:08d}"
    sec_total = t_us // 1_000_000
    us = t_us % 1_000_000
    hour, minute, second = 10 + sec_total // 3600, (sec_total // 60) % 60, sec_total % 60
    digits = [c[0:2], c[2:4], c[4:6], c[6:8], f"{year:04d}"[:2], f"{year:04d}"[2:],
              f"{month:02d}", f"{day:02d}", f"{hour:02d}", f"{minute:02d}", f"{second:02d}",
              f"{us:06d}"[0:2], f"{us:06d}"[2:4], f"{us:06d}"[4:6]]
    return [bcd(int(d)) for d in digits]


B16_HEADER_LEN = 1024


def b16_bytes(frame: np.ndarray, *, header_len: int = B16_HEADER_LEN, magic: bytes = b"PCO-",
              file_size: int | None = None, width: int | None = None,
              height: int | None = None) -> bytes:
    """A PCO ``.b16`` file as bytes: 'PCO-', int32 file size, header length, width, height.

    The pixel data (little-endian uint16 rows) start at ``header_len``. The
    keyword arguments let a caller lie in the header to make an inconsistent file.
    """
    h, w = frame.shape
    data = np.ascontiguousarray(frame, dtype="<u2").tobytes()
    total = header_len + len(data)
    head = magic + struct.pack("<iiii", total if file_size is None else file_size, header_len,
                               w if width is None else width, h if height is None else height)
    head = head + b"\0" * (header_len - len(head))
    return head + data


def write_b16_sequence(folder: Path, frames: Sequence[np.ndarray], stem: str = "rec_",
                       **header) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, frame in enumerate(frames):
        p = folder / f"{stem}{k + 1:06d}.b16"
        p.write_bytes(b16_bytes(frame, **header))
        paths.append(p)
    return paths


def write_toml(path: Path, entries: dict) -> Path:
    """A flat ``recording.toml``; values are written with ``repr``-like TOML syntax."""
    lines = []
    for key, value in entries.items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, str):
            text = '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
        elif isinstance(value, float) and np.isnan(value):
            text = "nan"
        elif isinstance(value, float) and np.isinf(value):
            text = "inf" if value > 0 else "-inf"
        elif isinstance(value, (list, tuple)):
            text = "[" + ", ".join(repr(v) for v in value) + "]"
        else:
            text = repr(value)
        lines.append(f"{key} = {text}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


VALID_TOML = {
    "pixel_size_um": 2.8,
    "frame_interval_ms": 0.2,
    "bit_depth": 12,
    "v0_mm_s": 0.5,
    "sliding_direction": "+x",
    "nu": 0.46,
    "shear_modulus_mpa": 0.6,
    "description": "catalogue test recording",
}


# --------------------------------------------------------------------------
# the catalogue
# --------------------------------------------------------------------------

@dataclass
class Prepared:
    """What a builder returns: the argv after ``detwave`` and the names the message may cite."""

    argv: list[str]
    names: list[str]
    out: Path | None = None
    # called after the run with the temp root; raises AssertionError if something was touched
    after: Callable[[Path], None] | None = None


@dataclass
class Case:
    id: str
    description: str
    build: Callable[[Path], Prepared]
    expected_exit: int = 2
    fragment: str = ""          # regular expression, matched case-insensitively
    issue: str = ""             # where the case comes from (recordings/analysis/link/reliability)
    input_label: str = ""       # the input as shown in docs/errors.md
    # the exception classes (names in pipeline.errors or builtins) that --debug may show
    errors: tuple = ()
    # a regular expression the message must NOT match (a wrong diagnosis)
    forbid: str = ""
    # a regular expression stderr must match whatever the exit status (a DetwaveWarning's line)
    stderr_fragment: str = ""
    # run in a child process under this address-space limit (MiB): the case is about the limit
    rlimit_as_mib: int | None = None


def _dirs(root: Path) -> tuple[Path, Path]:
    inp = root / "in"
    inp.mkdir(parents=True, exist_ok=True)
    outp = root / "out_parent"
    outp.mkdir(parents=True, exist_ok=True)
    return inp, outp / "results"


def _analyze(recording: Path | str, out: Path, *extra: str, meta: bool = True) -> list[str]:
    argv = ["analyze", os.fspath(recording), "--out", os.fspath(out), *COMMON_FLAGS]
    if meta:
        argv += META_FLAGS
    return argv + list(extra)


def _valid_stack(inp: Path, name: str = "still_contact.tif", **kw) -> Path:
    return write_tiff_stack(inp / name, strip_frames(**kw))


# ---- recordings (issue 3) ------------------------------------------------

def _missing_path(root):
    inp, out = _dirs(root)
    p = inp / "no_such_recording.tif"
    return Prepared(_analyze(p, out), ["no_such_recording.tif"], out)


def _empty_folder(root):
    inp, out = _dirs(root)
    p = inp / "empty_folder"
    p.mkdir()
    return Prepared(_analyze(p, out), ["empty_folder"], out)


def _empty_file(root):
    inp, out = _dirs(root)
    p = inp / "zero_bytes.tif"
    p.write_bytes(b"")
    return Prepared(_analyze(p, out), [p.name], out)


def _broken_symlink(root):
    inp, out = _dirs(root)
    p = inp / "link_to_unmounted_disk.tif"
    p.symlink_to(root / "mnt" / "camera" / "rec.tif")
    return Prepared(_analyze(p, out), [p.name], out)


def _not_a_recording(root):
    inp, out = _dirs(root)
    p = inp / "notes.txt"
    p.write_text("shear force 1.2 N at 0.5 mm/s, lens R = 16.25 mm\n", encoding="utf-8")
    return Prepared(_analyze(p, out), ["notes.txt"], out)


def _text_named_tif(root):
    inp, out = _dirs(root)
    p = inp / "looks_like.tif"
    p.write_bytes(b"this is not a TIFF file at all\n" * 40)
    return Prepared(_analyze(p, out), ["looks_like.tif"], out)


def _text_named_b16(root):
    inp, out = _dirs(root)
    p = inp / "looks_like.b16"
    p.write_bytes(b"JUNK" + b"\x01" * 2000)
    return Prepared(_analyze(p, out), ["looks_like.b16"], out)


def _truncated_tiff(root):
    inp, out = _dirs(root)
    p = inp / "truncated_stack.tif"
    write_tiff_stack(p, strip_frames(n=12))
    data = p.read_bytes()
    p.write_bytes(data[: int(len(data) * 0.55)])  # a half-copied file
    return Prepared(_analyze(p, out), ["truncated_stack.tif"], out)


def _truncated_b16(root):
    inp, out = _dirs(root)
    paths = write_b16_sequence(inp / "b16_truncated", strip_frames(n=6))
    data = paths[-1].read_bytes()
    paths[-1].write_bytes(data[: len(data) - 1000])
    return Prepared(_analyze(inp / "b16_truncated", out), [paths[-1].name, "b16_truncated"], out)


def _truncated_b16_single(root):
    inp, out = _dirs(root)
    p = inp / "single_truncated.b16"
    p.write_bytes(b16_bytes(strip_frames(n=1)[0])[:-3001])
    return Prepared(_analyze(p, out), [p.name], out)


def _b16_bad_size_field(root):
    inp, out = _dirs(root)
    p = inp / "bad_header.b16"
    frame = strip_frames(n=1)[0]
    real = len(b16_bytes(frame))
    p.write_bytes(b16_bytes(frame, file_size=real + 4096))
    return Prepared(_analyze(p, out), [p.name], out)


def _b16_bad_dims(root):
    inp, out = _dirs(root)
    p = inp / "bad_dims.b16"
    frame = strip_frames(n=1)[0]
    p.write_bytes(b16_bytes(frame, width=frame.shape[1] * 4, height=frame.shape[0] * 4))
    return Prepared(_analyze(p, out), [p.name], out)


def _b16_header_past_end(root):
    inp, out = _dirs(root)
    p = inp / "bad_offset.b16"
    frame = strip_frames(n=1)[0]
    raw = bytearray(b16_bytes(frame))
    struct.pack_into("<i", raw, 8, len(raw) + 10_000)  # pixel offset beyond the end of the file
    p.write_bytes(bytes(raw))
    return Prepared(_analyze(p, out), [p.name], out)


def _b16_negative_dims(root):
    inp, out = _dirs(root)
    p = inp / "negative_dims.b16"
    frame = strip_frames(n=1)[0]
    p.write_bytes(b16_bytes(frame, width=-frame.shape[1]))
    return Prepared(_analyze(p, out), [p.name], out)


def _b16_mixed_shapes(root):
    inp, out = _dirs(root)
    frames = list(strip_frames(n=5))
    frames[3] = strip_frames(n=1, h=40)[0]
    paths = write_b16_sequence(inp / "b16_mixed", frames)
    return Prepared(_analyze(inp / "b16_mixed", out), [paths[3].name, "b16_mixed"], out)


def _seq_mixed_shapes(root):
    inp, out = _dirs(root)
    frames = list(strip_frames(n=6))
    frames[2] = strip_frames(n=1, w=120)[0]
    paths = write_sequence(inp / "mixed_shapes_seq", frames)
    return Prepared(_analyze(inp / "mixed_shapes_seq", out), [paths[2].name, "mixed_shapes_seq"],
                    out)


def _seq_mixed_dtypes(root):
    inp, out = _dirs(root)
    frames = list(strip_frames(n=6))
    frames[4] = (frames[4] // 16).astype(np.uint8)
    paths = write_sequence(inp / "mixed_dtypes_seq", frames)
    return Prepared(_analyze(inp / "mixed_dtypes_seq", out), [paths[4].name, "mixed_dtypes_seq"],
                    out)


def _rgb_stack(root):
    inp, out = _dirs(root)
    grey = strip_frames(n=6)
    rgb = np.repeat((grey // 16).astype(np.uint8)[..., None], 3, axis=-1)
    p = write_tiff_stack(inp / "colour_stack.tif", rgb, photometric="rgb")
    return Prepared(_analyze(p, out), [p.name], out)


def _rgb_sequence(root):
    inp, out = _dirs(root)
    grey = strip_frames(n=4)
    rgb = np.repeat((grey // 16).astype(np.uint8)[..., None], 3, axis=-1)
    folder = inp / "rgb_seq"
    folder.mkdir()
    for k in range(len(rgb)):
        tifffile.imwrite(folder / f"rec_{k + 1:06d}.tif", rgb[k], photometric="rgb")
    return Prepared(_analyze(folder, out), ["rgb_seq", "rec_000001.tif"], out)


def _float_stack(root):
    inp, out = _dirs(root)
    p = write_tiff_stack(inp / "float_stack.tif", strip_frames(n=6).astype(np.float32) / 4095)
    return Prepared(_analyze(p, out), [p.name], out)


def _glob_no_match(root):
    inp, out = _dirs(root)
    _valid_stack(inp / "runs")
    pattern = os.fspath(inp / "runs" / "take7_*.tif")
    return Prepared(_analyze(pattern, out), ["take7_*.tif"], out)


def _folder_two_stacks(root):
    inp, out = _dirs(root)
    _valid_stack(inp / "two_stacks", "run_a.tif")
    _valid_stack(inp / "two_stacks", "run_b.tif")
    return Prepared(_analyze(inp / "two_stacks", out), ["two_stacks"], out)


def _no_pixel_size(root):
    inp, out = _dirs(root)
    p = _valid_stack(inp, "no_metadata.tif")
    argv = ["analyze", os.fspath(p), "--out", os.fspath(out), *COMMON_FLAGS,
            "--frame-interval-ms", "0.2", "--v0-mm-s", "0.5"]
    return Prepared(argv, ["pixel"], out)


def _no_frame_interval(root):
    inp, out = _dirs(root)
    p = _valid_stack(inp, "no_metadata.tif")
    argv = ["analyze", os.fspath(p), "--out", os.fspath(out), *COMMON_FLAGS,
            "--pixel-size-um", "2.8", "--v0-mm-s", "0.5"]
    return Prepared(argv, ["frame"], out)


# ---- analysis (issue 4) --------------------------------------------------

def _no_strip(root):
    inp, out = _dirs(root)
    p = _valid_stack(inp, "no_contact.tif", strip=False)
    return Prepared(_analyze(p, out), [p.name], out)


def _strip_along_y(root):
    inp, out = _dirs(root)
    # frames of 128 rows x 48 columns with the strip running down the rows
    p = write_tiff_stack(inp / "vertical_strip.tif", strip_frames(n=12, h=48, w=128, vertical=True))
    return Prepared(_analyze(p, out), [p.name], out)


def _too_few_frames(root):
    inp, out = _dirs(root)
    p = _valid_stack(inp, "two_frames.tif", n=2)
    return Prepared(_analyze(p, out), [p.name], out)


def _single_frame(root):
    inp, out = _dirs(root)
    p = _valid_stack(inp, "one_frame.tif", n=1)
    return Prepared(_analyze(p, out), [p.name], out)


def _too_dark(root):
    inp, out = _dirs(root)
    # a lens cap on: 12-bit camera reading only its dark level and read noise
    p = _valid_stack(inp, "too_dark.tif", background=2.0, contact=2.0, noise=1.0)
    return Prepared(_analyze(p, out), [p.name], out)


def _saturated(root):
    inp, out = _dirs(root)
    p = write_tiff_stack(inp / "saturated.tif", np.full((12, 48, 128), 4095, np.uint16))
    return Prepared(_analyze(p, out), [p.name], out)


def _timestamp_frame0_corrupt(root):
    """PCO timestamps on every frame but frame 0's is damaged, and no frame interval given:
    the stamps of the other frames still give the frame interval."""
    inp, out = _dirs(root)
    frames = strip_frames(n=12)
    for k in range(len(frames)):
        frames[k, 0, :14] = timestamp_pixels(k + 1, 1_000_000 + 200 * k)
    frames[0, 0, 6] = bcd(13)  # month 13
    p = write_tiff_stack(inp / "stamped.tif", frames)
    argv = ["analyze", os.fspath(p), "--out", os.fspath(out), *COMMON_FLAGS,
            "--pixel-size-um", "2.8", "--v0-mm-s", "0.5"]

    def after(root_: Path) -> None:
        import json

        params = json.loads((out / "summary.json").read_text(encoding="utf-8"))["parameters"]
        text = json.dumps(params["frame_interval_s"])
        assert "timestamp" in text, f"frame interval not from the timestamps: {text}"

    return Prepared(argv, [p.name], out, after)


def _nothing_measurable(root):
    """A clean still contact: valid, and the answer is an empty wave table with a reason."""
    inp, out = _dirs(root)
    p = _valid_stack(inp, "still_contact.tif")

    def after(root_: Path) -> None:
        import json

        waves = out / "waves.csv"
        summary = out / "summary.json"
        assert waves.is_file(), "waves.csv missing"
        lines = [ln for ln in waves.read_text(encoding="utf-8").splitlines() if ln.strip()]
        assert len(lines) == 1, f"expected a header-only waves.csv, got {len(lines)} lines"
        data = json.loads(summary.read_text(encoding="utf-8"))
        text = json.dumps(data).lower()
        assert "reason" in text, "summary.json gives no reason for the empty wave table"

    return Prepared(_analyze(p, out), [], out, after)


# ---- link / output (issue 5) ---------------------------------------------

def _snapshot(folder: Path) -> dict:
    snap = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            snap[os.fspath(p.relative_to(folder))] = (
                st.st_mode, st.st_size, st.st_mtime_ns,
                p.read_bytes() if p.is_file() else None)
    st = folder.stat()
    snap["."] = (st.st_mode, st.st_mtime_ns)
    return snap


def _out_exists(root):
    inp, out = _dirs(root)
    p = _valid_stack(inp)
    out.mkdir()
    (out / "waves.csv").write_text("wave_id,branch\n0,+\n", encoding="utf-8")
    (out / "summary.json").write_text('{"n_waves": 1}\n', encoding="utf-8")
    (out / "figures").mkdir()
    (out / "figures" / "montage.png").write_bytes(b"\x89PNG previous result")
    # make the old result visibly old, so that a rewrite of the same bytes is still caught
    for q in [out / "waves.csv", out / "summary.json", out / "figures" / "montage.png", out]:
        os.utime(q, ns=(1_600_000_000_000_000_000, 1_600_000_000_000_000_000))
    before = _snapshot(out.parent)

    def after(root_: Path) -> None:
        now = _snapshot(out.parent)
        assert now == before, "the existing result folder (or its parent) was changed"

    return Prepared(_analyze(p, out), ["results", "--force"], out, after)


def _out_force_not_a_result(root):
    """--force over a folder that no detwave run wrote (no summary.json): refused."""
    inp, out = _dirs(root)
    p = _valid_stack(inp)
    out.mkdir()
    (out / "thesis.txt").write_text("chapter 1", encoding="utf-8")
    before = _snapshot(out.parent)

    def after(root_: Path) -> None:
        assert _snapshot(out.parent) == before, "a folder that is not a result was changed"

    return Prepared(_analyze(p, out) + ["--force"], ["results"], out, after)


def _out_under_file(root):
    """Unwritable output place. Tests run as root in CI, where permission bits do not
    stop anything, so the parent of --out is a regular FILE: nobody can create it."""
    inp, _ = _dirs(root)
    p = _valid_stack(inp)
    blocker = root / "out_parent" / "a_regular_file.txt"
    blocker.write_text("not a folder\n", encoding="utf-8")
    out = blocker / "results"
    return Prepared(_analyze(p, out), ["a_regular_file.txt"], None)


def _out_is_file(root):
    inp, _ = _dirs(root)
    p = _valid_stack(inp)
    out = root / "out_parent" / "results.txt"
    out.write_text("my notes, do not overwrite\n", encoding="utf-8")
    before = out.read_bytes(), out.stat().st_mtime_ns

    def after(root_: Path) -> None:
        assert (out.read_bytes(), out.stat().st_mtime_ns) == before, "--out file was touched"

    return Prepared(_analyze(p, out), ["results.txt"], None, after)


def _out_holds_input(level: str):
    """--force with an --out that holds the recording: replacing it would delete the data."""
    def build(root):
        inp, _ = _dirs(root)
        if level == "sequence":
            folder = inp / "my_sequence"
            write_sequence(folder, strip_frames())
            rec, out = folder, folder
        else:
            rec = _valid_stack(inp / "lab_data" / "my_recordings")
            out = rec.parent if level == "parent" else rec.parent.parent
        return Prepared(_analyze(rec, out, "--force"), [out.name], out)
    return build


def _param(flag: str, value: str):
    def build(root):
        inp, out = _dirs(root)
        p = _valid_stack(inp)
        argv = ["analyze", os.fspath(p), "--out", os.fspath(out), *COMMON_FLAGS]
        given = dict(zip(META_FLAGS[::2], META_FLAGS[1::2]))
        given[flag] = value
        for k, v in given.items():
            argv += [k, v]
        return Prepared(argv, [flag, flag.lstrip("-").replace("-", "_")], out)
    return build


def _raw_flag(flag: str, value: str, names: list[str] | None = None):
    def build(root):
        inp, out = _dirs(root)
        p = _valid_stack(inp)
        return Prepared(_analyze(p, out, flag, value), names or [flag], out)
    return build


def _config_is_folder(root):
    inp, out = _dirs(root)
    p = _valid_stack(inp)
    folder = inp / "configs"
    folder.mkdir()
    return Prepared(_analyze(p, out, "--config", os.fspath(folder)), ["configs"], out)


def _config_case(entries: dict, names: list[str], raw: str | None = None, sidecar: bool = False):
    def build(root):
        inp, out = _dirs(root)
        if sidecar:
            folder = inp / "seq_with_sidecar"
            write_sequence(folder, strip_frames(n=12))
            cfg = folder / "recording.toml"
            rec = folder
        else:
            rec = _valid_stack(inp)
            cfg = inp / "recording.toml"
        if raw is not None:
            cfg.write_text(raw, encoding="utf-8")
        else:
            write_toml(cfg, entries)
        argv = ["analyze", os.fspath(rec), "--out", os.fspath(out), *COMMON_FLAGS]
        if not sidecar:
            argv += ["--config", os.fspath(cfg)]
        return Prepared(argv, names, out)
    return build


def _bad_toml(key, value):
    entries = dict(VALID_TOML)
    entries[key] = value
    return entries


def _missing_config(root):
    inp, out = _dirs(root)
    p = _valid_stack(inp)
    return Prepared(_analyze(p, out, "--config", os.fspath(inp / "missing.toml")),
                    ["missing.toml"], out)


def _force_csv(text: str | bytes | None, name: str = "force.csv", area: str | None = "25",
               names: list[str] | None = None):
    def build(root):
        inp, out = _dirs(root)
        p = _valid_stack(inp)
        csv = inp / name
        if isinstance(text, bytes):
            csv.write_bytes(text)
        elif text is not None:
            csv.write_text(text, encoding="utf-8")
        extra = ["--shear-force", os.fspath(csv)]
        if area is not None:
            extra += ["--contact-area-mm2", area]
        return Prepared(_analyze(p, out, *extra), names or [name], out)
    return build


def _force_without_area(root):
    inp, out = _dirs(root)
    p = _valid_stack(inp)
    csv = inp / "force.csv"
    t = np.arange(0, 0.0024, 0.0002)
    csv.write_text("time_s,force_n\n" + "".join(f"{a:.6f},{1.0 + a:.6f}\n" for a in t),
                   encoding="utf-8")
    return Prepared(_analyze(p, out, "--shear-force", os.fspath(csv)),
                    ["--contact-area-mm2", "contact_area", "contact area"], out)


def _unicode_path(root):
    """A path with spaces and non-ASCII characters must simply work."""
    inp, _ = _dirs(root)
    folder = inp / "Messungen Jänner 2026" / "PDMS µ-Kontakt  Nr 1"
    p = write_tiff_stack(folder / "Aufnahme ünd ñ 01.tif", strip_frames())
    out = root / "out_parent" / "Ergebnis ß é" / "résultats 1"

    def after(root_: Path) -> None:
        assert (out / "waves.csv").is_file(), "no waves.csv in the non-ASCII output folder"
        assert (out / "summary.json").is_file(), "no summary.json in the non-ASCII output folder"

    return Prepared(_analyze(p, out), [], out, after)


def _unicode_sequence(root):
    inp, _ = _dirs(root)
    folder = inp / "Serie mit Leerzeichen ü"
    write_sequence(folder, strip_frames(), stem="Bild ö_")
    out = root / "out_parent" / "out ü"

    def after(root_: Path) -> None:
        assert (out / "waves.csv").is_file(), "no waves.csv for the non-ASCII sequence"

    return Prepared(_analyze(folder, out), [], out, after)


def _other(argv_fn, names):
    """A case for another subcommand: ``argv_fn(root)`` gives the argv after ``detwave``."""
    def build(root):
        inp, out = _dirs(root)
        return Prepared(argv_fn(root), names, None)
    return build


def _synth_not_empty(root):
    folder = root / "in" / "synth_here"
    folder.mkdir(parents=True)
    (folder / "keep.txt").write_text("mine\n", encoding="utf-8")
    return ["synth", os.fspath(folder), "--quiet"]


# --------------------------------------------------------------------------

NOT_FOUND = r"not found|does not exist|no such|missing|cannot find"
NOT_FORMAT = r"not a|unknown|unrecogni[sz]|unsupported|format|cannot read|invalid|magic"
TRUNCATED = r"truncat|incomplete|short|ends|end of file|smaller|size|corrupt|cannot read"
INCONSISTENT = r"header|size|inconsistent|does not match|mismatch|truncat|width|height|offset"
SHAPE = r"shape|size|dimension|width|height|differ"
DTYPE = r"dtype|type|bit|differ|uint"
RGB = r"rgb|colou?r|channel|sample|grey|gray"
FLOAT = r"float|integer|dtype|type"
PARAM = r"positive|finite|range|must|invalid|nan|between|absurd|too (large|big|small)|greater|less"

CASES: list[Case] = [
    # recordings
    Case("missing-path", "the recording path does not exist", _missing_path,
         fragment=NOT_FOUND, issue="recordings", input_label="`analyze in/no_such_recording.tif`"),
    Case("empty-folder", "a folder with no frames in it", _empty_folder,
         fragment=r"empty|no (frames|images|tiff|\.?b16|recording|files?)|nothing|found",
         issue="recordings", input_label="`analyze in/empty_folder/`"),
    Case("empty-file", "a 0-byte .tif (a copy that never started)", _empty_file,
         fragment=r"empty|0 bytes|truncat|short", issue="recordings",
         input_label="`zero_bytes.tif` (0 bytes)"),
    Case("broken-symlink", "a symbolic link to a file that is not there", _broken_symlink,
         fragment=NOT_FOUND + r"|link", issue="recordings",
         input_label="symlink to an unmounted disk"),
    Case("not-a-recording", "a text file given as the recording", _not_a_recording,
         fragment=NOT_FORMAT, issue="recordings", input_label="`analyze in/notes.txt` (plain text)"),
    Case("text-named-tif", "a text file called .tif", _text_named_tif, fragment=NOT_FORMAT,
         issue="recordings", input_label="`looks_like.tif` containing text"),
    Case("text-named-b16", "a .b16 without the 'PCO-' magic", _text_named_b16,
         fragment=NOT_FORMAT + r"|pco", issue="recordings",
         input_label="`looks_like.b16` without 'PCO-' magic"),
    Case("truncated-tiff", "a multi-page TIFF cut at 55 % (half-copied)", _truncated_tiff,
         fragment=TRUNCATED, issue="recordings", input_label="multi-page TIFF cut at 55 %"),
    Case("truncated-b16", "last file of a .b16 sequence 1000 bytes short", _truncated_b16,
         fragment=TRUNCATED, issue="recordings", input_label=".b16 sequence, last file 1000 B short"),
    Case("truncated-b16-single", "a single .b16 file 3001 bytes short", _truncated_b16_single,
         fragment=TRUNCATED, issue="recordings", input_label="single .b16, 3001 B short"),
    Case("b16-size-field", ".b16 header file size larger than the file", _b16_bad_size_field,
         fragment=INCONSISTENT, issue="recordings", input_label=".b16 header: file size +4096"),
    Case("b16-dims", ".b16 header width/height 4x the data", _b16_bad_dims,
         fragment=INCONSISTENT, issue="recordings", input_label=".b16 header: width, height x4"),
    Case("b16-offset", ".b16 header length (pixel offset) beyond the end", _b16_header_past_end,
         fragment=INCONSISTENT, issue="recordings", input_label=".b16 header: pixel offset past end"),
    Case("b16-negative-width", ".b16 header with a negative width", _b16_negative_dims,
         fragment=INCONSISTENT, issue="recordings", input_label=".b16 header: width < 0"),
    Case("b16-mixed-shapes", ".b16 sequence, one frame of another height", _b16_mixed_shapes,
         fragment=SHAPE, issue="recordings", input_label=".b16 sequence, frame 4 is 40 rows"),
    Case("seq-mixed-shapes", "TIFF sequence, one frame of another width", _seq_mixed_shapes,
         fragment=SHAPE, issue="recordings", input_label="TIFF sequence, frame 3 is 120 px wide"),
    Case("seq-mixed-dtypes", "TIFF sequence, one frame uint8 among uint16", _seq_mixed_dtypes,
         fragment=DTYPE, issue="recordings", input_label="TIFF sequence, frame 5 is uint8"),
    Case("rgb-stack", "RGB multi-page TIFF", _rgb_stack, fragment=RGB, issue="recordings",
         input_label="RGB multi-page TIFF"),
    Case("rgb-sequence", "RGB numbered sequence", _rgb_sequence, fragment=RGB, issue="recordings",
         input_label="RGB numbered TIFF sequence"),
    Case("float-stack", "float32 frames", _float_stack, fragment=FLOAT, issue="recordings",
         input_label="float32 multi-page TIFF"),
    Case("glob-no-match", "a glob pattern that matches no file", _glob_no_match,
         fragment=r"match|no .*file|not found|does not exist", issue="recordings",
         input_label="`analyze 'runs/take7_*.tif'` (no match)"),
    Case("folder-two-stacks", "a folder holding two multi-page TIFFs (which one?)",
         _folder_two_stacks, fragment=r"two|several|more than one|multiple|which|ambigu|2 ",
         issue="recordings", input_label="folder with `run_a.tif` and `run_b.tif`"),
    Case("no-pixel-size", "no pixel size from flags, sidecar or tags", _no_pixel_size,
         fragment=r"pixel[ _-]?size|--pixel-size-um", issue="recordings",
         input_label="no `--pixel-size-um`, no sidecar, no tag"),
    Case("no-frame-interval", "no frame interval from flags, sidecar, timestamps or tags",
         _no_frame_interval, fragment=r"frame[ _-]?interval|--frame-interval-ms",
         issue="recordings", input_label="no `--frame-interval-ms`, no timestamps"),
    # analysis
    Case("no-strip", "a uniform grey field: no contact strip", _no_strip,
         fragment=r"strip|contact|channel", issue="analysis", input_label="uniform grey frames"),
    Case("strip-along-y", "the contact strip runs along y, not x", _strip_along_y,
         fragment=r"along x|orient|vertical|strip|channel|rotat|axis", issue="analysis",
         input_label="strip along y (transposed)",
         # the frames have plenty of contrast: blaming darkness/uniformity misleads the user
         forbid=r"no contrast|too dark|uniform"),
    Case("too-few-frames", "2 frames: fewer than a wave needs", _too_few_frames,
         fragment=r"frame", issue="analysis", input_label="2-frame recording"),
    Case("single-frame", "1 frame: a recording too short", _single_frame,
         fragment=r"frame", issue="reliability", input_label="1-frame recording"),
    Case("too-dark", "frames at the dark level only (lens cap on)", _too_dark,
         fragment=r"dark|contrast|intensity|strip|contact|signal|exposure|bright|light",
         issue="reliability", input_label="frames at dark level (values ≈ 2 of 4095)"),
    Case("saturated", "every pixel at the 12-bit maximum (overexposed)", _saturated,
         fragment=r"saturat|bright|contrast|strip|contact|exposure|uniform",
         issue="reliability", input_label="frames all at 4095 (overexposed)"),
    Case("timestamp-frame0-corrupt", "frame 0's PCO timestamp damaged: the others give the frame interval (exit 0)",
         _timestamp_frame0_corrupt, expected_exit=0,
         issue="recordings", input_label="PCO timestamps, frame 0's month = 13, no `--frame-interval-ms`"),
    Case("nothing-measurable", "a still contact: no wave; empty table with a reason (exit 0)",
         _nothing_measurable, expected_exit=0, issue="analysis",
         input_label="still contact, no wave (valid: empty `waves.csv`, reason in `summary.json`)"),
    # output
    Case("out-exists", "--out exists and no --force: nothing in it touched", _out_exists,
         fragment=r"exist|--force", issue="link", input_label="`--out results/` exists, no `--force`"),
    Case("out-force-not-a-result", "--force over a folder that is not a detwave result: nothing touched",
         _out_force_not_a_result, fragment=r"not a detwave result", issue="reliability",
         input_label="`--out my_documents/ --force` (no summary.json in it)"),
    Case("out-under-file", "--out inside a regular file (unwritable place, also as root)",
         _out_under_file, fragment=r"writ|creat|director|folder|not a|cannot|exist",
         issue="reliability", input_label="`--out a_regular_file.txt/results`"),
    Case("out-force-is-input-folder", "--out is the folder holding the recording, with --force",
         _out_holds_input("parent"),
         fragment=r"contain|inside|input|recording|data|would (delete|remove)",
         issue="reliability",
         input_label="`analyze my_recordings/still_contact.tif --out my_recordings --force`"),
    Case("out-force-is-ancestor", "--out is an ancestor of the recording, with --force",
         _out_holds_input("ancestor"),
         fragment=r"contain|inside|input|recording|data|would (delete|remove)",
         issue="reliability",
         input_label="`analyze lab_data/my_recordings/still_contact.tif --out lab_data --force`"),
    Case("out-force-is-sequence", "--out is the sequence folder itself, with --force",
         _out_holds_input("sequence"),
         fragment=r"contain|inside|input|recording|data|same|would (delete|remove)",
         issue="reliability", input_label="`analyze my_sequence/ --out my_sequence/ --force`"),
    Case("out-is-file", "--out names an existing regular file", _out_is_file,
         fragment=r"exist|file|director|folder|--force|not a", issue="reliability",
         input_label="`--out results.txt` (an existing file)"),
]

_PARAMS = [
    ("--pixel-size-um", ["0", "-2.8", "nan", "inf", "1e9"]),
    ("--frame-interval-ms", ["0", "-0.2", "nan", "1e9"]),
    ("--v0-mm-s", ["0", "-0.5", "nan", "1e9"]),
    ("--nu", ["0.7", "-0.1", "nan", "0.5000001"]),
    ("--shear-modulus-mpa", ["0", "-1", "nan", "1e9"]),
]
for _flag, _values in _PARAMS:
    for _v in _values:
        CASES.append(Case(f"flag{_flag}={_v}", f"{_flag} {_v}", _param(_flag, _v), fragment=PARAM,
                          issue="reliability", input_label=f"`{_flag} {_v}`"))

CASES += [
    Case("toml-unknown-key", "recording.toml with a misspelt key", _config_case(
        {**VALID_TOML, "pixel_size": 2.8}, ["pixel_size"]),
        fragment=r"unknown|unexpected|not a known|unrecogni|invalid|key", issue="reliability",
        input_label="`recording.toml`: `pixel_size = 2.8` (unknown key)"),
    Case("toml-unknown-key-sidecar", "sidecar recording.toml next to a sequence, unknown key",
         _config_case({**VALID_TOML, "frame_rate_hz": 5000}, ["frame_rate_hz"], sidecar=True),
         fragment=r"unknown|unexpected|not a known|unrecogni|invalid|key", issue="reliability",
         input_label="sidecar `recording.toml`: `frame_rate_hz = 5000`"),
    Case("toml-wrong-type-str", "pixel_size_um given as a string",
         _config_case(_bad_toml("pixel_size_um", "2.8"), ["pixel_size_um"]),
         fragment=r"number|type|float|must|str|invalid", issue="reliability",
         input_label='`recording.toml`: `pixel_size_um = "2.8"`'),
    Case("toml-wrong-type-bool", "frame_interval_ms given as a boolean",
         _config_case(_bad_toml("frame_interval_ms", True), ["frame_interval_ms"]),
         fragment=r"number|type|float|must|bool|invalid", issue="reliability",
         input_label="`recording.toml`: `frame_interval_ms = true`"),
    Case("toml-wrong-type-list", "v0_mm_s given as a list",
         _config_case(_bad_toml("v0_mm_s", [0.5, 0.6]), ["v0_mm_s"]),
         fragment=r"number|type|float|must|list|array|invalid", issue="reliability",
         input_label="`recording.toml`: `v0_mm_s = [0.5, 0.6]`"),
    Case("toml-bit-depth-float", "bit_depth given as 12.5",
         _config_case(_bad_toml("bit_depth", 12.5), ["bit_depth"]),
         fragment=r"integer|int|type|whole|must|invalid|range", issue="reliability",
         input_label="`recording.toml`: `bit_depth = 12.5`"),
    Case("toml-bad-direction", "sliding_direction neither +x nor -x",
         _config_case(_bad_toml("sliding_direction", "up"), ["sliding_direction"]),
         fragment=r"\+x|-x|must|one of|invalid", issue="reliability",
         input_label='`recording.toml`: `sliding_direction = "up"`'),
    Case("toml-nu-out-of-range", "nu = 0.7 in recording.toml",
         _config_case(_bad_toml("nu", 0.7), ["nu"]), fragment=PARAM, issue="reliability",
         input_label="`recording.toml`: `nu = 0.7`"),
    Case("toml-pixel-nan", "pixel_size_um = nan in recording.toml",
         _config_case(_bad_toml("pixel_size_um", float("nan")), ["pixel_size_um"]),
         fragment=PARAM, issue="reliability", input_label="`recording.toml`: `pixel_size_um = nan`"),
    Case("toml-negative-g", "shear_modulus_mpa = -0.6 in recording.toml",
         _config_case(_bad_toml("shear_modulus_mpa", -0.6), ["shear_modulus_mpa"]),
         fragment=PARAM, issue="reliability",
         input_label="`recording.toml`: `shear_modulus_mpa = -0.6`"),
    Case("toml-force-csv-missing", "recording.toml names a shear-force file that is not there",
         _config_case(_bad_toml("shear_force_csv", "kistler_run7.csv"),
                      ["kistler_run7.csv", "shear_force_csv"]),
         fragment=NOT_FOUND + r"|exist", issue="link",
         input_label='`recording.toml`: `shear_force_csv = "kistler_run7.csv"` (absent)'),
    Case("toml-syntax", "recording.toml that is not TOML",
         _config_case({}, ["recording.toml"], raw="pixel_size_um: 2.8\nframe interval = 0.2 ms\n"),
         fragment=r"toml|syntax|parse|invalid|line|expected", issue="reliability",
         input_label="`recording.toml` with YAML-like syntax"),
    Case("toml-table", "recording.toml with a nested table (the file is flat)",
         _config_case({}, ["camera"], raw='pixel_size_um = 2.8\n[camera]\nmodel = "dimax"\n'),
         fragment=r"unknown|unexpected|flat|table|key|invalid", issue="reliability",
         input_label="`recording.toml` with a `[camera]` table"),
    Case("config-is-folder", "--config names a folder", _config_is_folder,
         fragment=r"folder|director|not a (toml|file)", issue="link",
         input_label="`--config configs/` (a folder)"),
    Case("flag--pixel-size-um=abc", "--pixel-size-um abc (not a number)",
         _raw_flag("--pixel-size-um", "abc"), fragment=r"number|numeric|float|invalid",
         issue="reliability", input_label="`--pixel-size-um abc`"),
    Case("flag--sliding-direction=up", "--sliding-direction up (neither +x nor -x)",
         _raw_flag("--sliding-direction", "up"), fragment=r"\+x|-x|choice|must|one of",
         issue="link", input_label="`--sliding-direction up`"),
    Case("flag--workers=0", "--workers 0", _raw_flag("--workers", "0"),
         fragment=r"integer|positive|at least|must|from 1", issue="link",
         input_label="`--workers 0`"),
    Case("flag--sigma-r-over-g=nan", "--sigma-r-over-g nan", _raw_flag("--sigma-r-over-g", "nan"),
         fragment=PARAM, issue="link", input_label="`--sigma-r-over-g nan`"),
    Case("config-missing", "--config names a file that does not exist", _missing_config,
         fragment=NOT_FOUND, issue="link", input_label="`--config in/missing.toml` (absent)"),
    # shear force CSV
    Case("force-csv-garbage", "--shear-force CSV that is prose, not numbers",
         _force_csv("Kistler export\nthe dynamometer was off today\n"),
         fragment=r"column|numeric|number|parse|time|force|format|read|invalid|header",
         issue="link", input_label="`--shear-force` CSV of prose"),
    Case("force-csv-one-column", "--shear-force CSV with one column",
         _force_csv("time_s\n0.0\n0.001\n0.002\n"),
         fragment=r"column|force|time|two", issue="link",
         input_label="`--shear-force` CSV with one column"),
    Case("force-csv-non-numeric", "--shear-force CSV with a non-numeric value",
         _force_csv("time_s,force_n\n0.0,1.0\n0.001,abc\n0.002,1.2\n"),
         fragment=r"numeric|number|parse|row|line|value|invalid", issue="link",
         input_label="`--shear-force` CSV: `0.001,abc`"),
    Case("force-csv-empty", "--shear-force CSV that is empty", _force_csv(""),
         fragment=r"empty|no (data|rows)|column|read|parse|sample", issue="link",
         input_label="`--shear-force` empty file"),
    Case("force-csv-binary", "--shear-force CSV that is binary bytes",
         _force_csv(bytes(range(256)) * 4, name="force.bin.csv"),
         fragment=r"column|numeric|number|parse|decode|utf|text|format|read|invalid|binary",
         issue="link", input_label="`--shear-force` binary file"),
    Case("force-csv-time-backwards", "--shear-force CSV whose time goes backwards",
         _force_csv("time_s,force_n\n0.002,1.0\n0.001,1.1\n0.000,1.2\n"),
         fragment=r"time|increas|monoton|order|sort", issue="link",
         input_label="`--shear-force` CSV with decreasing time"),
    Case("force-csv-missing", "--shear-force names a file that does not exist",
         _force_csv(None, name="absent_force.csv"), fragment=NOT_FOUND, issue="link",
         input_label="`--shear-force absent_force.csv`"),
    Case("force-without-area", "--shear-force without --contact-area-mm2", _force_without_area,
         fragment=r"contact[ _-]?area|area", issue="link",
         input_label="`--shear-force` without `--contact-area-mm2`"),
    Case("flag--contact-area-mm2=0", "--contact-area-mm2 0", _force_csv(
        "time_s,force_n\n0.0,1.0\n0.001,1.1\n0.002,1.2\n", area="0",
        names=["--contact-area-mm2", "contact_area_mm2", "contact area"]),
        fragment=PARAM, issue="reliability", input_label="`--contact-area-mm2 0`"),
    # the other subcommands
    Case("synth-out-not-empty", "detwave synth into a folder that holds files",
         _other(_synth_not_empty, ["synth_here"]), fragment=r"not empty|exist|--force",
         issue="reliability", input_label="`synth synth_here/` (not empty)"),
    Case("synth-nu", "detwave synth --nu 0.7",
         _other(lambda r: ["synth", os.fspath(r / "out_parent" / "s"), "--nu", "0.7", "--quiet"],
                ["nu"]), fragment=PARAM, issue="reliability", input_label="`synth --nu 0.7`"),
    Case("synth-frames-not-int", "detwave synth --frames 1e9 (not an integer)",
         _other(lambda r: ["synth", os.fspath(r / "out_parent" / "s"), "--frames", "1e9"],
                ["--frames"]), fragment=r"int|whole|number|must", issue="reliability",
         input_label="`synth --frames 1e9`"),
    Case("theory-v0-over-c", "detwave theory solve --v0-over-c 1.0 (|V0/c| must be < 1)",
         _other(lambda r: ["theory", "solve", "--nu", "0.35", "--v0-over-c", "1.0",
                           "--tau-r-over-g", "0.5"], ["v0_over_c", "--v0-over-c"]),
         fragment=r"< ?1|must|range", issue="reliability",
         input_label="`theory solve --v0-over-c 1.0`"),
    Case("theory-nu-nan", "detwave theory solve --nu nan",
         _other(lambda r: ["theory", "solve", "--nu", "nan", "--v0-over-c", "0.1",
                           "--tau-r-over-g", "0.5"], ["nu", "--nu"]), fragment=PARAM,
         issue="reliability", input_label="`theory solve --nu nan`"),
    # must work
    Case("unicode-path", "spaces and non-ASCII characters in recording and --out paths",
         _unicode_path, expected_exit=0, issue="reliability",
         input_label="`Messungen Jänner 2026/PDMS µ-Kontakt  Nr 1/Aufnahme ünd ñ 01.tif`"),
    Case("unicode-sequence", "a numbered sequence with spaces and umlauts in names",
         _unicode_sequence, expected_exit=0, issue="reliability",
         input_label="sequence `Serie mit Leerzeichen ü/Bild ö_000001.tif` …"),
]


# public names for the cases of the other catalogue modules
dirs, analyze_argv, valid_stack, snapshot, force_csv = _dirs, _analyze, _valid_stack, _snapshot, _force_csv

from badinput_reliability import RELIABILITY_CASES  # noqa: E402 - needs the names above

CASES += RELIABILITY_CASES


def _default_errors(case: Case) -> tuple:
    cid = case.id
    if case.expected_exit != 2:
        return ()
    if cid.startswith("no-pixel") or cid.startswith("no-frame") or cid.startswith("timestamp"):
        return ("MetadataError",)
    if case.issue == "recordings":
        return ("RecordingError",)
    if case.issue == "analysis" or cid in ("single-frame", "too-dark", "saturated"):
        return ("AnalysisError", "RecordingError")
    if cid.startswith("out-"):
        return ("OutputError",)
    if cid.startswith("synth") or cid.startswith("theory"):
        return ("ParameterError", "OutputError", "ValueError")
    if cid == "flag--sliding-direction=up":
        return ("ParameterError", "ConfigError")
    if cid.startswith("flag") or cid in ("toml-nu-out-of-range", "toml-pixel-nan",
                                         "toml-negative-g"):
        return ("ParameterError", "ConfigError")
    if cid == "force-without-area":
        return ("ParameterError", "ConfigError", "MetadataError")
    if cid.startswith("toml") or cid.startswith("config") or cid.startswith("force"):
        return ("ConfigError", "ParameterError")
    return ("DetwaveError",)


for _c in CASES:
    if not _c.errors:
        _c.errors = _default_errors(_c)

CASE_IDS = [c.id for c in CASES]
assert len(set(CASE_IDS)) == len(CASE_IDS), "duplicate case ids"


def by_id(case_id: str) -> Case:
    for c in CASES:
        if c.id == case_id:
            return c
    raise KeyError(case_id)


# --------------------------------------------------------------------------
# running a case
# --------------------------------------------------------------------------

@dataclass
class Outcome:
    exit_code: int
    stderr: str
    stdout: str
    prepared: Prepared

    @property
    def message(self) -> str:
        lines = [ln for ln in self.stderr.splitlines() if ln.strip()]
        return lines[-1] if lines else ""


def snapshot_inputs(root: Path) -> dict:
    return _snapshot(root / "in") if (root / "in").exists() else {}


def run_in_process(argv: list[str]) -> tuple[int, str, str]:
    """Run ``pipeline.cli.main(argv)`` capturing stdout/stderr.

    An exception escaping ``main`` is what a user would see as a traceback:
    it is reported as exit status 1 with ``Traceback ... <type>: <message>`` on
    stderr, like the Python interpreter does.
    """
    import contextlib
    import io
    import traceback

    from pipeline.cli import main

    import warnings

    from pipeline.errors import DetwaveWarning

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
        # every warning shown on this stderr, as in a fresh `detwave` process (not once per
        # session, nor into pytest's own record)
        warnings.simplefilter("always", DetwaveWarning)
        warnings.showwarning = lambda msg, cat, fn, ln, file=None, line=None: err.write(
            warnings.formatwarning(msg, cat, fn, ln, line))
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:  # noqa: BLE001 - report, as the interpreter would
            err.write(traceback.format_exc())
            code = 1
    return int(code), out.getvalue(), err.getvalue()


def run_subprocess(argv: list[str], timeout: float = 300, *,
                   rlimit_as_mib: int | None = None) -> tuple[int, str, str]:
    import subprocess
    import sys

    env = dict(os.environ, PYTHONIOENCODING="utf-8", OPENBLAS_NUM_THREADS="1",
               OMP_NUM_THREADS="1", MPLBACKEND="Agg")
    preexec = None
    if rlimit_as_mib is not None:
        import resource

        def preexec():
            resource.setrlimit(resource.RLIMIT_AS, (rlimit_as_mib << 20, resource.RLIM_INFINITY))
        for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):   # the command must cap them itself
            env.pop(name)
    proc = subprocess.run([sys.executable, "-m", "pipeline", *argv], capture_output=True,
                          text=True, encoding="utf-8", errors="replace", timeout=timeout, env=env,
                          preexec_fn=preexec)
    return proc.returncode, proc.stdout, proc.stderr


def run_prepared(case: Case, argv: list[str], *, subprocess: bool = False) -> tuple[int, str, str]:
    """Run a built case: in this process, or a child (always for a case about a process limit)."""
    if case.rlimit_as_mib is not None:
        return run_subprocess(argv, rlimit_as_mib=case.rlimit_as_mib)
    return run_subprocess(argv) if subprocess else run_in_process(argv)


def run_case(case: Case, root: Path, *, subprocess: bool = False, debug: bool = False) -> Outcome:
    prep = case.build(root)
    argv = (["--debug"] if debug else []) + prep.argv
    code, out, err = run_prepared(case, argv, subprocess=subprocess)
    return Outcome(code, err, out, prep)


def problems(case: Case, outcome: Outcome) -> list[str]:
    """Everything wrong with an outcome, as sentences (empty when the case passes)."""
    import re

    bad = []
    err = outcome.stderr
    if outcome.exit_code != case.expected_exit:
        bad.append(f"exit status {outcome.exit_code}, expected {case.expected_exit}")
    if "Traceback" in err:
        bad.append("a traceback reached stderr")
    if case.stderr_fragment and not re.search(case.stderr_fragment, err, flags=re.IGNORECASE):
        bad.append(f"stderr does not match /{case.stderr_fragment}/")
    if case.expected_exit == 2:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        if len(lines) != 1:
            bad.append(f"{len(lines)} lines on stderr, expected exactly one")
        msg = lines[-1] if lines else ""
        if not msg.startswith("detwave: error:"):
            bad.append("the message does not start with 'detwave: error:'")
        if case.fragment and not re.search(case.fragment, msg, flags=re.IGNORECASE):
            bad.append(f"the message does not match /{case.fragment}/")
        if case.forbid and re.search(case.forbid, msg, flags=re.IGNORECASE):
            bad.append(f"the message gives a wrong reason (matches /{case.forbid}/)")
        names = outcome.prepared.names
        if names and not any(n.lower() in msg.lower() for n in names):
            bad.append(f"the message names none of {names}")
    return bad
