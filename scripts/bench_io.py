#!/usr/bin/env python
"""Benchmark: a 32-row band of a ~2 GB BigTIFF via ``Recording.rows`` vs reading it whole.

Writes a recording of uint16 frames to a temporary folder (BigTIFF, one
contiguous page per frame, like a camera export), then times

* ``rec.rows(r0, r0 + band)`` across all frames (memory-mapped byte ranges),
* ``tifffile.imread(path)[:, r0:r0 + band]`` (the whole file into memory),
* the same band through a read-only ``numpy.memmap`` of the file (the
  alternative detwave measured and did not take),
* a full streaming pass ``rec.iter_chunks(64)`` (for reference),

each with the file's pages evicted from the OS cache first (``posix_fadvise
DONTNEED``, "cold") and again with the file cached ("warm"). Optionally it
also times opening a numbered sequence of many small files (every header is
checked on open). With ``--fbf-pages`` it times opening TIFF files written one
frame per ``tifffile.TiffWriter.write()`` call (tifffile's default in a loop):
detwave's open beside tifffile's own ``TiffFile.series`` (one series per page,
quadratic in the pages; only timed up to ``--fbf-tifffile-max`` pages) and
tifffile with ``is_shaped=False``, with the ratios side by side. The temporary
files are deleted at the end.

Usage::

    python scripts/bench_io.py                 # ~2 GB, 1024 x 1024 frames, 32-row band
    python scripts/bench_io.py --size-gb 0.5 --seq-files 10000
    python scripts/bench_io.py --size-gb 0 --fbf-pages 2000,8000,50000
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import tifffile

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from pipeline.io import open_recording  # noqa: E402


def evict(path: Path) -> bool:
    """Drop a file's pages from the page cache (Linux); False where not supported."""
    if not hasattr(os, "posix_fadvise"):
        return False
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd) if os.access(path, os.W_OK) else None
        os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
    finally:
        os.close(fd)
    return True


def write_stack(path: Path, n: int, h: int, w: int) -> None:
    rng = np.random.default_rng(0)
    base = rng.integers(0, 4096, size=(h, w), dtype=np.uint16)
    with tifffile.TiffWriter(path, bigtiff=True) as tw:
        for i in range(n):
            frame = np.roll(base, i, axis=1)
            frame[0, 0] = i  # a frame number, checked after reading
            tw.write(frame, contiguous=True, photometric="minisblack")
    fd = os.open(path, os.O_RDONLY)
    os.fsync(fd)
    os.close(fd)


def frame_by_frame_table(tmp: Path, counts: list[int], tifffile_max: int, h: int = 96, w: int = 256) -> None:
    """Open times of frame-by-frame TIFFs: detwave vs tifffile, ratios side by side."""
    rows = []
    for n in counts:
        f = tmp / f"fbf_{n}.tif"
        with tifffile.TiffWriter(f) as tw:
            for i in range(n):
                tw.write(np.full((h, w), i % 4096, np.uint16))
        t_det, rec = timed(lambda: open_recording(f, sidecar=False))
        assert rec.shape == (n, h, w) and int(rec[n - 1][0, 0]) == (n - 1) % 4096
        rec.close()

        def tiff_series(**kw):
            with tifffile.TiffFile(f, **kw) as tif:
                return len(tif.series)

        t_flat, n_series = timed(lambda: tiff_series(is_shaped=False))
        assert n_series == 1
        t_shaped = timed(lambda: tiff_series())[0] if n <= tifffile_max else math.nan
        rows.append((n, t_det, t_flat, t_shaped))
        f.unlink()
    print("\nframe-by-frame TIFF (one TiffWriter.write() per frame, 96 x 256 uint16):")
    print("| pages | detwave open (s) | µs per page | tifffile series, is_shaped=False (s) | ratio detwave/that "
          "| tifffile series, default (s) | ratio default/detwave |")
    print("|---|---|---|---|---|---|---|")
    for n, t_det, t_flat, t_shaped in rows:
        shaped = "not timed (quadratic)" if math.isnan(t_shaped) else f"{t_shaped:.2f}"
        ratio = "" if math.isnan(t_shaped) else f"{t_shaped / t_det:.0f}x"
        print(f"| {n} | {t_det:.2f} | {t_det / n * 1e6:.0f} | {t_flat:.2f} | {t_det / t_flat:.1f} | {shaped} | {ratio} |")


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-gb", type=float, default=2.0)
    ap.add_argument("--height", type=int, default=1024)
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--band", type=int, default=32)
    ap.add_argument("--seq-files", type=int, default=0, help="also time opening a sequence of this many files")
    ap.add_argument("--fbf-pages", default="", help="comma-separated page counts of frame-by-frame TIFFs to open")
    ap.add_argument("--fbf-tifffile-max", type=int, default=8000,
                    help="time tifffile's default (quadratic) series only up to this many pages")
    ap.add_argument("--tmp", default=None, help="folder for the temporary files (default: system temp)")
    args = ap.parse_args(argv)

    h, w = args.height, args.width
    frame_bytes = h * w * 2
    n = max(1, int(args.size_gb * 1e9 // frame_bytes))
    tmp = Path(tempfile.mkdtemp(prefix="detwave_bench_io_", dir=args.tmp))
    try:
        if args.fbf_pages:
            frame_by_frame_table(tmp, [int(x) for x in args.fbf_pages.split(",")], args.fbf_tifffile_max)
        if args.size_gb <= 0:
            return 0
        f = tmp / "bench.tif"
        t_write, _ = timed(lambda: write_stack(f, n, h, w))
        size = f.stat().st_size
        r0 = h // 2 - args.band // 2
        r1 = r0 + args.band
        if hasattr(os, "getloadavg"):
            print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared machine)")
        print(f"file: {size / 1e9:.3f} GB BigTIFF, {n} frames of {h} x {w} uint16 (written in {t_write:.1f} s)")
        print(f"band: rows {r0}:{r1} ({args.band} rows) across all frames = "
              f"{n * args.band * w * 2 / 1e6:.1f} MB")
        rows = []
        for cache in ("cold", "warm"):
            if cache == "cold" and not evict(f):
                continue
            t_open, rec = timed(lambda: open_recording(f, bit_depth=12))
            offsets = rec._offsets.copy()  # byte offset of each frame's pixels (from tifffile's page layout)
            b0 = rec.bytes_read
            t_rows, band = timed(lambda: rec.rows(r0, r1))
            read_rows = rec.bytes_read - b0
            assert band.shape == (n, args.band, w)
            rec.close()
            if cache == "cold":
                evict(f)
            t_whole, whole = timed(lambda: tifffile.imread(f)[:, r0:r1].copy())
            assert np.array_equal(whole, band), "rows() differs from tifffile.imread"
            del whole
            if cache == "cold":
                evict(f)

            def via_memmap():
                mm = np.memmap(f, dtype=np.uint8, mode="r")
                out = np.empty((n, args.band, w), np.uint16)
                for k, off in enumerate(offsets):
                    a = int(off) + r0 * w * 2
                    out[k] = np.frombuffer(mm[a : a + args.band * w * 2], dtype="<u2").reshape(args.band, w)
                return out

            t_mmap, via = timed(via_memmap)
            assert np.array_equal(via, band)
            del via
            if cache == "cold":
                evict(f)
            rec = open_recording(f, bit_depth=12)
            t_stream, count = timed(lambda: sum(len(c) for _, c in rec.iter_chunks(64)))
            assert count == n
            rec.close()
            rows.append((cache, t_open, t_rows, read_rows, t_whole, t_mmap, t_stream))
        print()
        print("| cache | open (s) | rows() band (s) | bytes read by rows() | imread whole + slice (s) "
              "| ratio whole/rows | numpy.memmap band (s) | iter_chunks full pass (s) |")
        print("|---|---|---|---|---|---|---|---|")
        for cache, t_open, t_rows, read_rows, t_whole, t_mmap, t_stream in rows:
            print(f"| {cache} | {t_open:.3f} | {t_rows:.3f} | {read_rows / 1e6:.1f} MB "
                  f"({read_rows / size * 100:.2f} % of file) | {t_whole:.2f} | {t_whole / t_rows:.0f}x "
                  f"| {t_mmap:.3f} | {t_stream:.2f} |")
        if args.seq_files:
            d = tmp / "seq"
            d.mkdir()
            small = np.zeros((64, 64), np.uint16)
            for k in range(args.seq_files):
                tifffile.imwrite(d / f"img_{k + 1:06d}.tif", small)
            t_seq, rec = timed(lambda: open_recording(d))
            t_band, _ = timed(lambda: rec.rows(10, 20))
            print(f"\nsequence of {args.seq_files} files (64 x 64): open with every header checked "
                  f"{t_seq:.2f} s ({t_seq / args.seq_files * 1e3:.2f} ms per file), rows(10, 20) {t_band:.2f} s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"\ntemporary files removed: {not tmp.exists()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
