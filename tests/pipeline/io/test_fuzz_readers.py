"""Fuzzing the recording readers: damaged files raise only the project's errors.

Valid small recordings are written independently of :mod:`pipeline` (tifffile
for TIFF, a byte-level writer for PCO ``.b16``, BCD timestamp pixels written by
hand), then damaged by hypothesis: bits flipped, bytes set, 32-bit fields
overwritten with awkward values (0, -1, 2**31-1, ...) near the TIFF IFDs and
the ``.b16`` header, bytes inserted or deleted, the file truncated; files of a
numbered sequence deleted, renamed, duplicated or joined by strays.

The property: :func:`pipeline.io.open_recording` and every read of the
recording (frames, slices, ``rows()``, ``iter_chunks()``, metadata, timestamps,
``identity()``) either work and return arrays of the advertised shape, or raise
a :class:`pipeline.errors.DetwaveError` subclass - never IndexError,
struct.error, a tifffile error, MemoryError or anything else.

This is the short CI profile (60 examples per target); ``scripts/fuzz_long.py``
runs the same targets with thousands of examples.
"""
from __future__ import annotations

import os
import struct
import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np
import tifffile
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from badinput_cases import b16_bytes, bcd, strip_frames, timestamp_pixels
from pipeline.errors import DetwaveError

CI = settings(max_examples=60, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

PIXEL = 2.8e-6
DT = 2e-4
MAX_FRAMES_READ = 40

AWKWARD_INTS = [0, 1, -1, 2, 7, 255, 256, 65535, 65536, 2**31 - 1, -2**31, 2**24, 10**9]


# --------------------------------------------------------------------------
# valid seed files
# --------------------------------------------------------------------------

def _frames(n=5, h=16, w=24, seed=1):
    return strip_frames(n=n, h=h, w=w, seed=seed)


@lru_cache(maxsize=None)
def seed_tiff(kind: str = "classic") -> tuple[bytes, tuple[int, ...]]:
    """A valid multi-page TIFF as bytes, and the offsets of its IFDs (the fragile parts)."""
    frames = _frames()
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "seed.tif"
        kwargs = dict(photometric="minisblack")
        if kind == "bigtiff":
            kwargs["bigtiff"] = True
        elif kind in ("zlib", "lzw", "zstd", "packbits"):
            # compressed pages: the codec sees the damage, not a memmap
            kwargs["compression"] = kind
        elif kind == "tiled":
            kwargs["tile"] = (16, 16)
        elif kind == "imagej":
            kwargs = dict(imagej=True, metadata={"axes": "TYX"})
        elif kind == "pcoraw":  # BigTIFF with camera text in tag 50495 and a description
            text = b"Camera: pco.dimax\nFrame rate: 5000 Hz\nExposure time: 100 us\n"
            kwargs.update(bigtiff=True, description="Frame rate [fps]: 5000",
                          extratags=[(50495, 7, len(text), text, True)])
        if kind == "frame_by_frame":  # one TiffWriter.write() call per frame: one 'shaped' series each
            with tifffile.TiffWriter(p) as tw:
                for fr in frames:
                    tw.write(fr)
        else:
            tifffile.imwrite(p, frames, **kwargs)
        data = p.read_bytes()
        with tifffile.TiffFile(p) as tf:
            offsets = tuple(int(page.offset) for page in tf.pages)
    return data, offsets


@lru_cache(maxsize=None)
def seed_b16() -> bytes:
    return b16_bytes(_frames(n=1)[0])


@lru_cache(maxsize=None)
def seed_timestamp_frames(n: int = 6) -> np.ndarray:
    frames = _frames(n=n, h=16, w=32)
    for k in range(n):
        frames[k, 0, :14] = timestamp_pixels(k + 1, 59_999_900 + k * 200)  # crosses a minute
    return frames


# --------------------------------------------------------------------------
# mutations
# --------------------------------------------------------------------------

def mutations(hot: tuple[int, ...] = (0,)):
    """Strategy: a list of byte-level damages.

    Half of the examples are destructive (positions biased towards ``hot``
    offsets, i.e. IFDs/headers; 32-bit fields overwritten; bytes inserted,
    deleted; truncation), so the reader's checks are exercised; the other half
    are gentle (a few bits or bytes changed anywhere, mostly in pixel data), so
    that files still open and the frame/row reading paths are exercised too.
    """
    pos = st.one_of(
        st.integers(0, 2**20),                                     # anywhere (taken modulo size)
        st.tuples(st.sampled_from(hot), st.integers(0, 200)).map(sum),  # near an IFD / header
    )
    one = st.one_of(
        st.tuples(st.just("flip"), pos, st.integers(0, 7)),
        st.tuples(st.just("set"), pos, st.integers(0, 255)),
        st.tuples(st.just("int32"), pos, st.sampled_from(AWKWARD_INTS)),
        st.tuples(st.just("int16"), pos, st.sampled_from([0, 1, 2, 3, 4, 7, 16, 255, 65535])),
        st.tuples(st.just("insert"), pos, st.binary(min_size=1, max_size=12)),
        st.tuples(st.just("delete"), pos, st.integers(1, 64)),
        st.tuples(st.just("truncate"), st.one_of(st.integers(0, 64), st.integers(0, 2**20))),
    )
    gentle = st.one_of(
        st.tuples(st.just("flip"), st.integers(0, 2**20), st.integers(0, 7)),
        st.tuples(st.just("set"), st.integers(0, 2**20), st.integers(0, 255)),
    )
    return st.one_of(st.lists(one, min_size=1, max_size=4),
                     st.lists(gentle, min_size=1, max_size=3))


def apply(data: bytes, muts) -> bytes:
    buf = bytearray(data)
    for m in muts:
        kind = m[0]
        n = max(len(buf), 1)
        if kind == "flip":
            i = m[1] % n
            if buf:
                buf[i] ^= 1 << m[2]
        elif kind == "set":
            if buf:
                buf[m[1] % n] = m[2]
        elif kind == "int32":
            i = m[1] % n
            chunk = struct.pack("<i", m[2]) if m[2] < 2**31 else struct.pack("<I", m[2])
            buf[i:i + 4] = chunk
        elif kind == "int16":
            i = m[1] % n
            buf[i:i + 2] = struct.pack("<H", m[2])
        elif kind == "insert":
            i = m[1] % (len(buf) + 1)
            buf[i:i] = m[2]
        elif kind == "delete":
            i = m[1] % n
            del buf[i:i + m[2]]
        elif kind == "truncate":
            del buf[m[1] % (len(buf) + 1):]
    return bytes(buf)


# --------------------------------------------------------------------------
# the property
# --------------------------------------------------------------------------

def exercise(path: Path, **kwargs) -> str:
    """Open ``path`` and read every part of it; only DetwaveError may escape.

    Returns ``"read"`` when everything was read, else ``"rejected: <ErrorClass>"``
    (``scripts/fuzz_long.py`` tallies these).
    """
    from pipeline.io import open_recording

    rec = None
    try:
        rec = open_recording(path, **kwargs)
        n = len(rec)
        shape = tuple(rec.shape)
        assert len(shape) == 3 and shape[0] == n, f"shape {shape} vs len {n}"
        _ = np.dtype(rec.dtype)
        h, w = shape[1], shape[2]
        picks = sorted({0, n // 2, n - 1} if n > MAX_FRAMES_READ else set(range(n)))
        for i in picks:
            if i < 0:
                continue
            frame = np.asarray(rec[i])
            assert frame.shape == (h, w), f"frame {i} has shape {frame.shape}, rec.shape {shape}"
        if n:
            block = np.asarray(rec[0:min(n, 3)])
            assert block.shape == (min(n, 3), h, w), block.shape
            r1 = min(h, 3)
            band = np.asarray(rec.rows(0, r1))
            assert band.shape == (n, r1, w), f"rows(0, {r1}) -> {band.shape}"
            band = np.asarray(rec.rows(h // 2, h, frames=[0, n - 1]))
            assert band.shape[1:] == (h - h // 2, w), band.shape
            seen = 0
            for first, chunk in rec.iter_chunks(2):
                chunk = np.asarray(chunk)
                assert first == seen and chunk.shape[1:] == (h, w), (first, chunk.shape)
                seen += chunk.shape[0]
                if seen > MAX_FRAMES_READ:
                    break
            if n <= MAX_FRAMES_READ:
                assert seen == n, f"iter_chunks gave {seen} frames of {n}"
        md = rec.metadata
        times = getattr(md, "frame_times_s", None)
        if times is not None:
            times = np.asarray(times, dtype=float)
            assert times.shape == (n,), f"frame_times_s shape {times.shape} for {n} frames"
            # documented: a frame whose timestamp did not decode is listed in
            # bad_timestamps and gets an interpolated time: every time is finite
            assert np.all(np.isfinite(times)), "non-finite frame times"
        _ = md.dropped_frames
        mask = np.asarray(rec.valid_mask)
        assert mask.shape == (h, w), mask.shape
        ident = rec.identity()
        assert isinstance(ident, dict)
        outcome = "read"
    except DetwaveError as exc:
        outcome = f"rejected: {type(exc).__name__}"
    finally:
        close = getattr(rec, "close", None)
        if callable(close):
            try:
                close()
            except DetwaveError:
                pass
        del rec
    return outcome


def _in_tmp(name: str, data: bytes, **kwargs) -> str:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / name
        p.write_bytes(data)
        return exercise(p, **kwargs)


# --------------------------------------------------------------------------
# targets (plain functions: the CI tests and scripts/fuzz_long.py share them)
# --------------------------------------------------------------------------

def target_tiff(muts, kind="classic"):
    data, offsets = seed_tiff(kind)
    return _in_tmp("rec.tif", apply(data, muts), pixel_size_m=PIXEL, frame_interval_s=DT)


def target_bigtiff(muts):
    return target_tiff(muts, "bigtiff")


def target_imagej(muts):
    return target_tiff(muts, "imagej")


def target_zlib(muts):
    return target_tiff(muts, "zlib")


def target_lzw(muts):
    return target_tiff(muts, "lzw")


def target_zstd(muts):
    return target_tiff(muts, "zstd")


def target_tiled(muts):
    return target_tiff(muts, "tiled")


def target_frame_by_frame(muts):
    return target_tiff(muts, "frame_by_frame")


def target_pcoraw(muts):
    data, _ = seed_tiff("pcoraw")
    return _in_tmp("rec.pcoraw", apply(data, muts), pixel_size_m=PIXEL, sidecar=False)


def target_timestamp_decoder(args):
    """The public decoders on raw pixel values: a Timestamp/None or arrays, never an exception."""
    from pipeline.io import (decode_timestamp, decode_timestamps, dropped_from_counters,
                             find_timestamp_shift, frame_interval_from_timestamps)

    rows, shift, bit_depth = args
    rows = np.asarray(rows, dtype=np.uint16).reshape(-1, 14)
    ts = decode_timestamp(rows[0], shift)
    assert ts is None or hasattr(ts, "counter")
    found = find_timestamp_shift(rows[0], bit_depth)
    assert found is None or isinstance(found, (int, np.integer))
    if found is not None:  # decode with the shift the detector found, as the reader does
        shift = int(found)
    counters, times, bad = decode_timestamps(rows, shift)
    assert len(counters) == len(times) == len(rows)
    dropped = dropped_from_counters(np.asarray(counters))
    assert isinstance(dropped, list)
    dt = frame_interval_from_timestamps(np.asarray(counters), np.asarray(times))
    assert dt is None or (np.isfinite(dt) and dt > 0), dt
    return "decoded" if np.any(np.asarray(counters) >= 0) else "no timestamp"


def _damaged_valid_rows(edits):
    rows = seed_timestamp_frames()[:, 0, :14].astype(np.int64).copy()
    msb = False
    for frame, pixel, value in edits:
        if value is None:
            msb = True
        else:
            rows[frame % len(rows), pixel] = value
    if msb:
        rows = (rows << 4) & 0xFFFF
    return rows.ravel().tolist()


def _ts_rows():
    """Raw timestamp pixels: valid rows with a few damaged pixels, or random values."""
    good = st.sampled_from([bcd(k) for k in range(100)])
    px = st.one_of(good, st.integers(0, 65535), good.map(lambda v: v << 4))
    n = st.integers(1, 6)
    random_rows = n.flatmap(lambda k: st.lists(px, min_size=14 * k, max_size=14 * k))
    edit = st.tuples(st.integers(0, 5), st.integers(0, 13),
                     st.one_of(good, st.integers(0, 65535), st.none()))
    damaged = st.lists(edit, max_size=3).map(_damaged_valid_rows)
    return st.tuples(st.one_of(damaged, random_rows),
                     st.sampled_from([0, 0, 4, 2, 8, 15, 16]),
                     st.sampled_from([None, 8, 12, 14, 16]))


def target_b16(muts):
    return _in_tmp("rec.b16", apply(seed_b16(), muts), pixel_size_m=PIXEL, frame_interval_s=DT)


B16_FIELDS = st.fixed_dictionaries({
    "magic": st.sampled_from([b"PCO-", b"PCO-", b"PCO_", b"\0\0\0\0"]),
    "file_size": st.one_of(st.none(), st.sampled_from(AWKWARD_INTS), st.integers(-2**31, 2**31 - 1)),
    "header_len": st.one_of(st.just(1024), st.sampled_from([0, 4, 19, 20, 128, 512, 4096]),
                            st.integers(0, 5000)),
    "width": st.one_of(st.none(), st.sampled_from(AWKWARD_INTS), st.integers(-5, 100)),
    "height": st.one_of(st.none(), st.sampled_from(AWKWARD_INTS), st.integers(-5, 100)),
    "cut": st.integers(-3000, 0),
})


def target_b16_header(fields):
    """A .b16 written with arbitrary header fields (the byte writer lies as told)."""
    f = dict(fields)
    cut = f.pop("cut")
    hl = f.pop("header_len")
    frame = _frames(n=1, h=10, w=12)[0]
    data = b16_bytes(frame, header_len=max(hl, 20), **f)
    if hl < 20:  # a header length smaller than the header itself
        raw = bytearray(data)
        struct.pack_into("<i", raw, 8, hl)
        data = bytes(raw)
    if cut:
        data = data[:cut]
    return _in_tmp("rec.b16", data, pixel_size_m=PIXEL, frame_interval_s=DT)


SEQ_OPS = st.lists(st.one_of(
    st.tuples(st.just("mutate"), st.integers(0, 3), mutations((0, 8))),
    st.tuples(st.just("delete"), st.integers(0, 3)),
    st.tuples(st.just("rename"), st.integers(0, 3),
              st.sampled_from(["rec_000009.tif", "rec_1.tif", "rec_0000001.tif", "REC_000002.TIF",
                               "rec_000002.tiff", "rec_-00001.tif", "rec_000002.tif.part",
                               "rec_ 00003.tif", "rec_000002.b16"])),
    st.tuples(st.just("stray"), st.sampled_from(["Thumbs.db", ".DS_Store", "rec_000005.txt",
                                                 "notes.tif", "rec_000005.tif", "._rec_000001.tif"]),
              st.binary(max_size=64)),
    st.tuples(st.just("empty"), st.integers(0, 3)),
), min_size=1, max_size=4)


@lru_cache(maxsize=None)
def _seq_seed() -> tuple[tuple[str, bytes], ...]:
    frames = _frames(n=4)
    out = []
    with tempfile.TemporaryDirectory() as d:
        for k, fr in enumerate(frames):
            p = Path(d) / f"rec_{k + 1:06d}.tif"
            tifffile.imwrite(p, fr, photometric="minisblack")
            out.append((p.name, p.read_bytes()))
    return tuple(out)


def target_sequence(ops, via_first_file=False):
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d) / "seq"
        folder.mkdir()
        for name, data in _seq_seed():
            (folder / name).write_bytes(data)
        for op in ops:
            files = sorted(folder.iterdir())
            if op[0] == "stray":
                (folder / op[1]).write_bytes(op[2])
                continue
            if not files:
                continue
            victim = files[op[1] % len(files)]
            if op[0] == "mutate":
                victim.write_bytes(apply(victim.read_bytes(), op[2]))
            elif op[0] == "delete":
                victim.unlink()
            elif op[0] == "rename":
                victim.rename(folder / op[2])
            elif op[0] == "empty":
                victim.write_bytes(b"")
        target = folder
        if via_first_file:
            files = sorted(folder.iterdir())
            target = files[0] if files else folder
        return exercise(target, pixel_size_m=PIXEL, frame_interval_s=DT)


def target_sequence_first_file(ops):
    return target_sequence(ops, via_first_file=True)


TS_OPS = st.lists(st.one_of(
    st.tuples(st.just("pixel"), st.integers(0, 5), st.integers(0, 13), st.integers(0, 65535)),
    st.tuples(st.just("bcd"), st.integers(0, 5), st.integers(0, 13), st.integers(0, 99)),
    st.tuples(st.just("msb"), st.sampled_from([12, 14, 16])),   # MSB-aligned data
    st.tuples(st.just("swap"), st.integers(0, 5), st.integers(0, 5)),
    st.tuples(st.just("drop"), st.integers(0, 5)),
), min_size=1, max_size=5)


def target_timestamps(ops, give_interval=False):
    """PCO BCD timestamp pixels damaged: bad digits, month 13, counters going back, ..."""
    frames = seed_timestamp_frames().copy().astype(np.uint16)
    keep = list(range(len(frames)))
    for op in ops:
        if op[0] == "pixel":
            frames[op[1], 0, op[2]] = op[3]
        elif op[0] == "bcd":
            frames[op[1], 0, op[2]] = bcd(op[3])
        elif op[0] == "msb":
            shift = 16 - op[1]
            frames[:, 0, :14] = (frames[:, 0, :14].astype(np.uint32) << shift) & 0xFFFF
        elif op[0] == "swap":
            frames[[op[1], op[2]]] = frames[[op[2], op[1]]]
        elif op[0] == "drop" and len(keep) > 1:
            keep.pop(op[1] % len(keep))
    data = frames[keep]
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "ts.tif"
        tifffile.imwrite(p, data, photometric="minisblack")
        kwargs = dict(pixel_size_m=PIXEL)
        if give_interval:
            kwargs["frame_interval_s"] = DT
        return exercise(p, **kwargs)


def target_timestamps_with_interval(ops):
    return target_timestamps(ops, give_interval=True)


TARGETS = {
    "tiff": (lambda: mutations(seed_tiff("classic")[1] + (0,)), target_tiff),
    "bigtiff": (lambda: mutations(seed_tiff("bigtiff")[1] + (0,)), target_bigtiff),
    "imagej": (lambda: mutations(seed_tiff("imagej")[1] + (0,)), target_imagej),
    "tiff_zlib": (lambda: mutations(seed_tiff("zlib")[1] + (0,)), target_zlib),
    "tiff_tiled": (lambda: mutations(seed_tiff("tiled")[1] + (0,)), target_tiled),
    "tiff_lzw": (lambda: mutations(seed_tiff("lzw")[1] + (0,)), target_lzw),
    "tiff_zstd": (lambda: mutations(seed_tiff("zstd")[1] + (0,)), target_zstd),
    "tiff_frame_by_frame": (lambda: mutations(seed_tiff("frame_by_frame")[1] + (0,)), target_frame_by_frame),
    "pcoraw": (lambda: mutations(seed_tiff("pcoraw")[1] + (0,)), target_pcoraw),
    "timestamp_decoder": (_ts_rows, target_timestamp_decoder),
    "b16_bytes": (lambda: mutations((0, 4, 8, 12, 16)), target_b16),
    "b16_header": (lambda: B16_FIELDS, target_b16_header),
    "sequence": (lambda: SEQ_OPS, target_sequence),
    "sequence_first_file": (lambda: SEQ_OPS, target_sequence_first_file),
    "timestamps": (lambda: TS_OPS, target_timestamps),
    "timestamps_interval": (lambda: TS_OPS, target_timestamps_with_interval),
}


# --------------------------------------------------------------------------
# the CI profile
# --------------------------------------------------------------------------

def test_seeds_are_valid_recordings():
    """The unmutated seeds open and read as what was written (else the fuzzing is moot)."""
    from pipeline.io import open_recording

    with tempfile.TemporaryDirectory() as d:
        for kind in ("classic", "bigtiff", "imagej", "zlib", "tiled", "lzw", "zstd", "frame_by_frame", "pcoraw"):
            p = Path(d) / (f"{kind}.pcoraw" if kind == "pcoraw" else f"{kind}.tif")
            p.write_bytes(seed_tiff(kind)[0])
            rec = open_recording(p, pixel_size_m=PIXEL, frame_interval_s=DT)
            np.testing.assert_array_equal(np.asarray(rec[0:5]), _frames())
        rec = open_recording(p, sidecar=False)  # the pcoraw seed: its frame rate is the camera's
        assert rec.metadata.sources["frame_interval_s"] == "camera"
        p = Path(d) / "one.b16"
        p.write_bytes(seed_b16())
        rec = open_recording(p, pixel_size_m=PIXEL, frame_interval_s=DT)
        np.testing.assert_array_equal(np.asarray(rec[0]), _frames(n=1)[0])
        p = Path(d) / "ts.tif"
        tifffile.imwrite(p, seed_timestamp_frames(), photometric="minisblack")
        rec = open_recording(p, pixel_size_m=PIXEL)
        assert rec.metadata.has_timestamps
        np.testing.assert_allclose(np.diff(rec.metadata.frame_times_s), DT, rtol=1e-9)
    # every target accepts its own undamaged input (no mutation at all)
    target_sequence([])
    target_timestamps([])


@CI
@given(mutations(seed_tiff("classic")[1] + (0,)))
@example([("truncate", 100)])
@example([("int32", 8 + 2 + 12 * 0 + 8, 2**31 - 1)])
def test_fuzz_tiff(muts):
    target_tiff(muts)


@CI
@given(mutations(seed_tiff("bigtiff")[1] + (0,)))
def test_fuzz_bigtiff(muts):
    target_bigtiff(muts)


@CI
@given(mutations(seed_tiff("imagej")[1] + (0,)))
def test_fuzz_imagej_tiff(muts):
    target_imagej(muts)


@CI
@given(mutations(seed_tiff("zlib")[1] + (0,)))
def test_fuzz_zlib_tiff(muts):
    target_zlib(muts)


@CI
@given(mutations(seed_tiff("lzw")[1] + (0,)))
def test_fuzz_lzw_tiff(muts):
    target_lzw(muts)


@CI
@given(mutations(seed_tiff("zstd")[1] + (0,)))
def test_fuzz_zstd_tiff(muts):
    target_zstd(muts)


@CI
@given(mutations(seed_tiff("tiled")[1] + (0,)))
def test_fuzz_tiled_tiff(muts):
    target_tiled(muts)


@CI
@given(mutations(seed_tiff("frame_by_frame")[1] + (0,)))
def test_fuzz_frame_by_frame_tiff(muts):
    target_frame_by_frame(muts)


@CI
@given(mutations(seed_tiff("pcoraw")[1] + (0,)))
def test_fuzz_pcoraw(muts):
    target_pcoraw(muts)


@CI
@given(_ts_rows())
def test_fuzz_timestamp_decoder(args):
    target_timestamp_decoder(args)


@CI
@given(mutations((0, 4, 8, 12, 16)))
@example([("truncate", 3)])
@example([("int32", 12, 0)])
@example([("int32", 16, -1)])
def test_fuzz_b16_bytes(muts):
    target_b16(muts)


@CI
@given(B16_FIELDS)
def test_fuzz_b16_header(fields):
    target_b16_header(fields)


@CI
@given(SEQ_OPS)
def test_fuzz_sequence(ops):
    target_sequence(ops)


@CI
@given(SEQ_OPS)
def test_fuzz_sequence_first_file(ops):
    target_sequence_first_file(ops)


@CI
@given(TS_OPS)
@example([("bcd", 2, 6, 13)])            # month 13
@example([("swap", 1, 4)])               # counter goes backwards
@example([("msb", 12)])                  # MSB-aligned 12-bit data
def test_fuzz_timestamps(ops):
    target_timestamps(ops)


@CI
@given(TS_OPS)
def test_fuzz_timestamps_with_interval(ops):
    target_timestamps_with_interval(ops)


def test_targets_table_matches_tests():
    """scripts/fuzz_long.py runs exactly these targets; keep the table honest."""
    names = {n for n in globals() if n.startswith("test_fuzz_")}
    assert len(TARGETS) == len(names), (sorted(TARGETS), sorted(names))
    assert os.path.basename(__file__) == "test_fuzz_readers.py"
