#!/usr/bin/env python
"""Benchmark: detwave's streaming analysis against the disk's limit and a naive baseline.

Generates a large recording in a temporary folder (default 1024 x 512 px x
4000 frames uint16 = 4.2 GB, as one BigTIFF and as a numbered sequence, plus
a half-length BigTIFF to check that the cost is linear in the number of
frames), then measures in one run, each in its own subprocess so that its peak
memory is its own:

(a) ``raw``: the physical limit, every byte of the file(s) read once through a
    memory map (summed as uint64 words, the cheapest computation that touches
    every byte), warm cache and cold cache (the files' pages evicted with
    ``posix_fadvise(DONTNEED)``, or ``/proc/sys/vm/drop_caches`` as root);
(b) ``analyze``: ``detwave analyze RECORDING --out DIR`` (the real command),
    warm cache (``--cold-analyze`` adds a cold-cache run);
(c) ``naive``: ``tifffile.imread`` of the whole stack, then the same per-frame
    work detwave's streaming pass does (contact/detached masks and the detached
    fraction along the space-time lines), on the in-memory array.

It prints one table: seconds, frames/s, MB/s, CPU seconds, peak RSS (as
``ru_maxrss`` from ``wait4``, and sampled anonymous/file-backed RSS from
``/proc``), throughput relative to (a) and speed-up over (c).

Targets (issue 6): (b) >= 0.5 x throughput of (a); peak RSS of (b) <= 512 MB on
the 4 GB recording while (c) needs the whole stack; cost linear in frames.

Usage::

    python scripts/bench.py                   # the full 4 GB run (~10 GB written to /tmp)
    python scripts/bench.py --small           # a quick check (~60 MB)
    python scripts/bench.py --frames 1000 --keep --data-dir /tmp/bench

The data are deleted at the end unless ``--keep``; with ``--data-dir`` pointing
at a kept folder, existing files of the right size are reused.
"""
from __future__ import annotations

import argparse
import json
import mmap
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
MB = 1e6


# ---------------------------------------------------------------------------
# data generation
# ---------------------------------------------------------------------------

def _synth_block(width: int, height: int, n_block: int, seed: int = 0):
    """A block of ``n_block`` frames with real ± waves, repeated to make the recording.

    Uses detwave's own forward model (pipeline.synth) when it is available,
    at the benchmark's frame size; tiling a block keeps generation at disk
    speed. The block starts and ends in the stick phase so that the seams are
    invisible to the analysis. Returns (frames uint16 (n, h, w), meta dict).
    """
    try:
        from pipeline import synth
    except ImportError:
        synth = None
    if synth is not None and hasattr(synth, "SynthConfig"):
        try:
            return _synth_block_pipeline(synth, width, height, n_block, seed)
        except Exception as exc:  # the renderer's options may differ: fall back, say so
            print(f"bench: pipeline.synth failed ({type(exc).__name__}: {exc}); "
                  f"using the built-in block renderer", file=sys.stderr)
    return _synth_block_simple(width, height, n_block, seed)


def _synth_block_pipeline(synth, width, height, n_block, seed):
    # Alternating '+' and '-' waves, one per 200-frame slot (the period dx/V0 at
    # these defaults), both crossing the view in ~150 frames, so a block of an
    # even number of slots begins and ends in the stick phase and tiles cleanly
    # (the texture jumps by the block's total slip at a seam; the waves do not).
    cfg = synth.SynthConfig(width=width, height=height, n_frames=n_block, seed=seed,
                            n_waves=max(1, n_block // 200), wave_branch="both", wave_c_m_s=0.1)
    frames = np.empty((n_block, height, width), np.uint16)
    for i, f in enumerate(synth.iter_frames(cfg)):
        frames[i] = f
    meta = {"pixel_size_m": cfg.pixel_size_m, "frame_interval_s": cfg.frame_interval_s,
            "v0_m_s": cfg.v0_m_s, "n_waves_per_block": cfg.n_waves}
    return frames, {"renderer": "pipeline.synth", **meta}


def _synth_block_simple(width, height, n_block, seed):
    """Built-in fallback: a dark contact strip on a bright field, two detached bands.

    One '+' wave (bright detached pocket crossing the strip along +x) and one
    '-' wave (along -x) per block, with shot/read noise. Only used when
    pipeline.synth cannot be called.
    """
    rng = np.random.default_rng(seed)
    y = np.arange(height)[:, None]
    x = np.arange(width)[None, :]
    y0, half = height / 2, height * 0.18
    strip = np.abs(y - y0) < half
    base = np.where(strip, 900.0, 3200.0) * np.ones((1, width))
    frames = np.empty((n_block, height, width), np.uint16)
    # wave 1 (+x) in the first half of the block, wave 2 (-x) in the second
    t1 = np.arange(int(0.1 * n_block), int(0.45 * n_block))
    t2 = np.arange(int(0.55 * n_block), int(0.9 * n_block))
    for i in range(n_block):
        img = base.copy()
        for ts, sign in ((t1, +1), (t2, -1)):
            if ts.size and ts[0] <= i <= ts[-1]:
                s = (i - ts[0]) / max(ts.size - 1, 1)
                xc = (s if sign > 0 else 1 - s) * (width + 80) - 40
                pocket = strip & (np.abs(x - xc) < 20) & (np.abs(y - y0) < half * 0.8)
                img[pocket] = 2600.0
        img += rng.normal(0, 25, img.shape)
        frames[i] = np.clip(img, 0, 4095).astype(np.uint16)
    meta = {"renderer": "built-in", "pixel_size_m": 5e-6, "frame_interval_s": 1e-4,
            "v0_m_s": 1e-3}
    return frames, meta


def _frames_from_block(block: np.ndarray, n: int):
    for i in range(n):
        yield block[i % len(block)]


def write_bigtiff(path: Path, block: np.ndarray, n: int) -> None:
    import tifffile

    h, w = block.shape[1:]
    tmp = path.with_name(path.name + ".partial")
    # From an iterator: one uncompressed contiguous series, never the whole stack in memory.
    tifffile.imwrite(tmp, data=_frames_from_block(block, n), shape=(n, h, w), dtype=np.uint16,
                     bigtiff=True, photometric="minisblack")
    os.replace(tmp, path)


def write_sequence(folder: Path, block: np.ndarray, n: int) -> None:
    import tifffile

    tmp = folder.with_name(folder.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    digits = max(5, len(str(n - 1)))
    for i, frame in enumerate(_frames_from_block(block, n)):
        tifffile.imwrite(tmp / f"frame_{i:0{digits}d}.tif", frame, photometric="minisblack")
    shutil.rmtree(folder, ignore_errors=True)
    os.replace(tmp, folder)


def files_of(path: Path) -> list[Path]:
    return sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]


def size_of(path: Path) -> int:
    return sum(p.stat().st_size for p in files_of(path))


# ---------------------------------------------------------------------------
# children (run as `python bench.py _child KIND ...`)
# ---------------------------------------------------------------------------

def child_raw(paths: list[str]) -> dict:
    """Touch every byte once through a memory map, 64 MiB windows (bounded RSS)."""
    total = 0
    nbytes = 0
    step = 64 << 20
    for p in paths:
        for f in files_of(Path(p)):
            fd = os.open(f, os.O_RDONLY)
            try:
                size = os.fstat(fd).st_size
                for off in range(0, size, step):
                    n = min(step, size - off)
                    mm = mmap.mmap(fd, n, offset=off, access=mmap.ACCESS_READ)
                    words = n // 8
                    a = np.frombuffer(mm, np.uint64, count=words)
                    total += int(a.sum())  # wraps modulo 2**64: only a checksum
                    total += int(np.frombuffer(mm, np.uint8, offset=words * 8).sum())
                    del a
                    mm.close()
                    nbytes += n
            finally:
                os.close(fd)
    return {"bytes": nbytes, "checksum": total % (1 << 64)}


def child_naive(path: str, workers: int, meta: dict) -> dict:
    """Load the whole stack with tifffile.imread, then the streaming pass's per-frame work.

    The per-frame work is detwave's own (pipeline.masks.build_mask_model, then
    pipeline.spacetime.stream_spacetime: normalised frame, contact/detached
    masks, detached fraction and intensity along the lines), called on the
    in-memory array, so (b) and (c) do the same arithmetic per frame; (b)
    additionally detects and fits the waves, measures slip, links to theory
    and writes the report.
    """
    import tifffile

    t0 = time.perf_counter()
    if Path(path).is_dir():
        stack = tifffile.imread(files_of(Path(path)))
    else:
        stack = tifffile.imread(path)
    t_read = time.perf_counter() - t0
    t1 = time.perf_counter()
    impl = "pipeline.masks + pipeline.spacetime"
    try:
        from pipeline.masks import build_mask_model
        from pipeline.measure import ArrayRecording
        from pipeline.spacetime import stream_spacetime
    except ImportError:
        impl = "fallback threshold"
        work = _fallback_work(stack)
        checksum = float(sum(float(np.sum(work(f))) for f in stack))
    else:
        dt = meta.get("frame_interval_s") or 1e-4
        rec = ArrayRecording(stack, pixel_size_m=meta.get("pixel_size_m"), frame_interval_s=dt)
        mm = build_mask_model(rec)
        from pipeline.parallel import stream_workers
        map_tasks, empty = stream_workers(workers)
        st = stream_spacetime(rec, mm, np.arange(len(stack)) * dt, map_tasks=map_tasks, empty=empty,
                              progress=False)
        checksum = float(np.nansum(st.channel.detached))
    t_work = time.perf_counter() - t1
    return {"frames": int(len(stack)), "read_s": t_read, "work_s": t_work, "work_impl": impl,
            "workers": workers, "checksum": checksum}


def _fallback_work(stack: np.ndarray):
    """Threshold once on the first frames; per frame contact mask and detached fraction."""
    sample = stack[: min(len(stack), 16)].astype(np.float32).mean(0)
    thr = float(np.median(sample))
    channel = sample < thr

    def work(frame):
        contact = frame < thr
        detached = channel & ~contact
        return detached.sum(0) / np.maximum(channel.sum(0), 1)

    return work


def child_gen(data: Path, w: int, h: int, block_n: int, n_big: int, n_half: int,
              sequence: bool) -> dict:
    """Render the block once and write every recording of the benchmark (reusing what exists)."""
    frame_b = h * w * 2
    big, half, seq = data / f"big_{n_big}.tif", data / f"half_{n_half}.tif", data / f"seq_{n_big}"
    targets = [(big, n_big, write_bigtiff), (half, n_half, write_bigtiff)]
    if sequence:
        targets.append((seq, n_big, write_sequence))
    todo = [t for t in targets if not (t[0].exists() and size_of(t[0]) >= t[1] * frame_b
                                        and (data / "meta.json").exists())]
    for path, _, _ in targets:
        if all(path != t[0] for t in todo):
            print(f"bench: reusing {path}", file=sys.stderr)
    if not todo:
        return json.loads((data / "meta.json").read_text())
    t0 = time.perf_counter()
    cache = data / f"block_{w}x{h}x{block_n}.npy"
    # a longer cached block of the same frame size serves too (its first frames)
    cached = [p for p in data.glob(f"block_{w}x{h}x*.npy")
              if int(p.stem.rsplit("x", 1)[1]) >= block_n]
    if cached and (data / "block_meta.json").exists():
        block = np.array(np.load(cached[0], mmap_mode="r")[:block_n])
        meta = json.loads((data / "block_meta.json").read_text())
    else:
        block, meta = _synth_block(w, h, block_n)
        np.save(cache, block)
        (data / "block_meta.json").write_text(json.dumps(meta))
    print(f"bench: rendered a {block_n}-frame block ({meta['renderer']}) in "
          f"{time.perf_counter() - t0:.1f} s", file=sys.stderr)
    for path, n, writer in todo:
        t0 = time.perf_counter()
        writer(path, block, n)
        print(f"bench: wrote {path.name}: {size_of(path) / MB:.0f} MB in "
              f"{time.perf_counter() - t0:.1f} s", file=sys.stderr)
    (data / "meta.json").write_text(json.dumps(meta))
    return meta


def child_theory(nu: float) -> dict:
    """Existence diagram over a 200 x 200 grid of (tau_r/G, V0/c) for one nu (best of 3)."""
    from theory import existence

    tau = np.linspace(0.0, 2.0, 200)
    v = np.concatenate([np.linspace(-0.95, -0.005, 100), np.linspace(0.005, 0.95, 100)])
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        g = existence.admissibility_grid(tau, v, nu=nu)
        best = min(best, time.perf_counter() - t0)
    return {"grid_s": best, "shape": list(g.shape), "admissible_fraction": float(g.mean())}


def child_main(argv: list[str]) -> int:
    kind, rest = argv[0], argv[1:]
    t0 = time.perf_counter()
    if kind == "theory":
        info = child_theory(float(rest[0]))
    elif kind == "gen":
        d, w, h, b, nb, nh, sq = rest
        info = child_gen(Path(d), int(w), int(h), int(b), int(nb), int(nh), sq == "1")
    elif kind == "raw":
        info = child_raw(rest)
    elif kind == "naive":
        info = child_naive(rest[0], int(rest[1]), json.loads(rest[2]))
    else:
        raise SystemExit(f"unknown child {kind}")
    info["inner_s"] = time.perf_counter() - t0
    print("BENCH_JSON " + json.dumps(info), flush=True)
    return 0


# ---------------------------------------------------------------------------
# measuring a subprocess
# ---------------------------------------------------------------------------

def _proc_rss(pid: int) -> tuple[int, int]:
    """(RssAnon, RssFile) in bytes of a live process, 0s if gone."""
    anon = file_ = 0
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("RssAnon:"):
                    anon = int(line.split()[1]) * 1024
                elif line.startswith("RssFile:") or line.startswith("RssShmem:"):
                    file_ += int(line.split()[1]) * 1024
    except OSError:
        pass
    return anon, file_


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as fh:
            return [int(x) for x in fh.read().split()]
    except OSError:
        return []


def _tree(pid: int) -> list[int]:
    """``pid`` and all its descendants (detwave's forked workers)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo.extend(_children(p))
    return out


def _tree_pss(pid: int) -> int:
    """Proportional set size (bytes) of a process tree: each page shared between the
    parent and its forked workers counted once in all (``/proc/PID/smaps_rollup``)."""
    total = 0
    for p in _tree(pid):
        try:
            with open(f"/proc/{p}/smaps_rollup") as fh:
                for line in fh:
                    if line.startswith("Pss:"):
                        total += int(line.split()[1]) * 1024
                        break
        except OSError:  # the process ended between listing and reading: it holds nothing now
            pass
    return total


def run_measured(cmd: list[str], env=None) -> dict:
    """Run ``cmd``; its wall time, CPU time and peak RSS, of that command alone.

    Under ``/usr/bin/time -v`` when available: a forked child's ``ru_maxrss``
    starts from its parent's resident size (Linux keeps the high-water mark
    across exec), so the small ``time`` process is put in between. Anonymous
    and file-backed RSS (memory-mapped file pages, reclaimable) are sampled
    from ``/proc`` every 50 ms.
    """
    timer = "/usr/bin/time" if os.path.exists("/usr/bin/time") else None
    full = [timer, "-v", *cmd] if timer else cmd
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.Popen(full, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            text=True)
    import threading

    out_chunks: list[str] = []
    err_chunks: list[str] = []

    def _drain(stream, sink):
        for line in stream:
            sink.append(line)

    th = [threading.Thread(target=_drain, args=(proc.stdout, out_chunks), daemon=True),
          threading.Thread(target=_drain, args=(proc.stderr, err_chunks), daemon=True)]
    for t in th:
        t.start()
    peak_anon = peak_file = peak_pss = n_procs = 0
    while True:
        pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
        if pid == proc.pid:
            break
        target = (_children(proc.pid) or [proc.pid])[0] if timer else proc.pid
        a, f = _proc_rss(target)
        peak_anon, peak_file = max(peak_anon, a), max(peak_file, f)
        peak_pss = max(peak_pss, _tree_pss(target))
        n_procs = max(n_procs, len(_tree(target)))
        time.sleep(0.05)
    wall = time.perf_counter() - t0
    for t in th:
        t.join(timeout=5)
    proc.returncode = os.waitstatus_to_exitcode(status)
    stdout, stderr = "".join(out_chunks), "".join(err_chunks)
    maxrss = ru.ru_maxrss * 1024
    cpu = ru.ru_utime + ru.ru_stime
    if timer:
        for line in stderr.splitlines():
            line = line.strip()
            if line.startswith("Maximum resident set size (kbytes):"):
                maxrss = int(line.split(":")[1]) * 1024
            elif line.startswith("Exit status:"):
                proc.returncode = int(line.split(":")[1])
        stderr = stderr.split("\tCommand being timed:")[0]
    info = {}
    for line in stdout.splitlines():
        if line.startswith("BENCH_JSON "):
            info = json.loads(line[len("BENCH_JSON "):])
    return {"wall_s": wall, "cpu_s": cpu, "maxrss_b": maxrss, "load": load,
            "peak_anon_b": peak_anon, "peak_file_b": peak_file, "peak_tree_pss_b": peak_pss,
            "n_procs": n_procs, "rc": proc.returncode,
            "stderr": stderr[-3000:], "stdout": stdout[-3000:], "info": info}


def evict(paths: list[Path]) -> str:
    """Drop the files' pages from the page cache; returns how (or why not)."""
    try:
        for p in paths:
            for f in files_of(p):
                fd = os.open(f, os.O_RDONLY)
                try:
                    os.fdatasync(fd)
                    os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
                finally:
                    os.close(fd)
        return "posix_fadvise(DONTNEED)"
    except (AttributeError, OSError):
        pass
    try:
        os.sync()
        with open("/proc/sys/vm/drop_caches", "w") as fh:
            fh.write("3\n")
        return "drop_caches"
    except OSError:
        return ""


def cached_fraction(path: Path) -> float | None:
    """Fraction of the file(s) in the page cache (util-linux fincore), None if unknown."""
    exe = shutil.which("fincore")
    if not exe:
        return None
    files = files_of(path)
    try:
        out = subprocess.run([exe, "--bytes", "--noheadings", "--output", "RES", *map(str, files)],
                             capture_output=True, text=True, timeout=120).stdout.split()
        return sum(int(x) for x in out) / max(size_of(path), 1)
    except (OSError, ValueError, subprocess.SubprocessError):
        return None


# ---------------------------------------------------------------------------
# main
# ---------------------------------------------------------------------------

def detwave_cmd() -> list[str]:
    exe = shutil.which("detwave")
    return [exe] if exe else [sys.executable, "-m", "pipeline"]


def analyze_cmd(rec: Path, out: Path, meta: dict, workers: int) -> list[str]:
    cmd = [*detwave_cmd(), "analyze", str(rec), "--out", str(out), "--quiet", "--force"]
    if meta.get("pixel_size_m"):
        cmd += ["--pixel-size-um", repr(meta["pixel_size_m"] * 1e6)]
    if meta.get("frame_interval_s"):
        cmd += ["--frame-interval-ms", repr(meta["frame_interval_s"] * 1e3)]
    if meta.get("v0_m_s"):
        cmd += ["--v0-mm-s", repr(meta["v0_m_s"] * 1e3)]
    if workers is not None:
        cmd += ["--workers", str(workers)]
    return cmd


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=4000, help="frames of the large recording")
    ap.add_argument("--width", type=int, default=1024)
    ap.add_argument("--height", type=int, default=512)
    ap.add_argument("--block", type=int, default=400,
                    help="frames rendered with waves, repeated to make the recording")
    ap.add_argument("--small", action="store_true", help="quick run: 256 x 128 x 400 frames")
    ap.add_argument("--data-dir", type=Path, help="where to write the data (default: a new /tmp folder)")
    ap.add_argument("--keep", action="store_true", help="keep the data at the end")
    ap.add_argument("--workers", type=int, default=2, help="threads of detwave analyze (--workers)")
    ap.add_argument("--naive-workers", type=int, default=1,
                    help="threads of the naive baseline's per-frame pass (default 1, a plain script)")
    ap.add_argument("--no-sequence", action="store_true", help="skip the numbered-sequence format")
    ap.add_argument("--no-naive", action="store_true", help="skip the naive baseline")
    ap.add_argument("--no-cold", action="store_true", help="skip cold-cache runs")
    ap.add_argument("--cold-analyze", action="store_true",
                    help="also run (b) on a cold cache (the raw read always is, unless --no-cold)")
    ap.add_argument("--json", type=Path, help="also write the measurements as JSON here")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run each warm (b) this many times and report the fastest (default 1)")
    ap.add_argument("--cold-pairs", type=int, default=1,
                    help="with --cold-analyze: measure (a) cold and (b) cold this many times "
                         "in alternation and print each pair's ratio (default 1)")
    args = ap.parse_args(argv)
    if args.small:
        args.width, args.height, args.frames, args.block = 256, 128, 400, 200
    n_big, n_half = args.frames, args.frames // 2
    block_n = min(args.block, n_half)

    own_dir = args.data_dir is None
    data = Path(tempfile.mkdtemp(prefix="detwave-bench-", dir="/tmp")) if own_dir else args.data_dir
    data.mkdir(parents=True, exist_ok=True)
    print(f"bench: data in {data}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores",
          file=sys.stderr)
    rows = []
    try:
        h, w = args.height, args.width
        frame_b = h * w * 2
        big, half, seq = data / f"big_{n_big}.tif", data / f"half_{n_half}.tif", data / f"seq_{n_big}"
        # Generated in a child: the block of frames never inflates this process,
        # whose size every later child would otherwise start from.
        gen = [sys.executable, str(HERE), "_child", "gen", str(data), str(w), str(h), str(block_n),
               str(n_big), str(n_half), "0" if args.no_sequence else "1"]
        r = subprocess.run(gen, stdout=subprocess.PIPE, text=True)
        if r.returncode != 0:
            raise SystemExit("bench: generating the recordings failed")
        meta = json.loads((data / "meta.json").read_text())

        def raw(path, label, cold):
            how = "warm"
            if cold:
                how = evict([path])
                if not how:
                    rows.append({"what": f"(a) raw read, {label}, cold", "note": "cold cache unavailable"})
                    return None
            else:
                run_measured([sys.executable, str(HERE), "_child", "raw", str(path)])  # warm it
            r = run_measured([sys.executable, str(HERE), "_child", "raw", str(path)])
            # The limit is the read itself: the interpreter's start-up is not part of it.
            if r["info"].get("inner_s"):
                r["wall_s"] = r["info"]["inner_s"]
            r.update(what=f"(a) raw read, {label}, {'cold' if cold else 'warm'}",
                     frames=n_of[path], bytes=size_of(path), note=how if cold else "")
            rows.append(r)
            return r

        def analyze(path, label, cold):
            note = ""
            if cold:
                note = evict([path]) or "cold cache unavailable"
            else:
                frac = cached_fraction(path)
                if frac is not None and frac < 0.99:  # make it warm
                    run_measured([sys.executable, str(HERE), "_child", "raw", str(path)])
            out = data / f"out_{path.name}_{'cold' if cold else 'warm'}"
            # Shared or virtual machines vary by tens of percent from run to run:
            # the best of --repeat runs is the machine's speed, all walls are printed.
            runs = []
            for i in range(1 if cold else max(1, args.repeat)):
                if i and cold:
                    evict([path])
                runs.append(run_measured(analyze_cmd(path, out, meta, args.workers)))
                if runs[-1]["rc"] != 0:
                    break
                runs[-1]["summary"] = _read_summary(out)
            r = min(runs, key=lambda x: (x["rc"] != 0, x["wall_s"]))
            if len(runs) > 1:
                note = (note + " " if note else "") + \
                    f"best of {len(runs)}: " + "/".join(f"{x['wall_s']:.1f}" for x in runs) + " s"
            nw, stages = None, {}
            try:
                summ = r.pop("summary", None) or {}
                nw = summ["counts"]["n_waves"]
                stages = _stage_timings(summ)
            except (ValueError, AttributeError, KeyError, TypeError):
                pass
            for x in runs:
                x.pop("summary", None)
            r.update(what=f"(b) detwave analyze, {label}, {'cold' if cold else 'warm'}",
                     frames=n_of[path], bytes=size_of(path), note=note,
                     n_waves=nw, stages=stages)
            rows.append(r)
            if r["rc"] != 0:
                print(f"bench: detwave analyze failed (rc {r['rc']}):\n{r['stderr']}", file=sys.stderr)
            return r

        def naive(path, label):
            frac = cached_fraction(path)
            if frac is None or frac < 0.99:   # warm, as labelled (a cold run may have just evicted it)
                run_measured([sys.executable, str(HERE), "_child", "raw", str(path)])
            r = run_measured([sys.executable, str(HERE), "_child", "naive", str(path),
                              str(args.naive_workers), json.dumps(meta)])
            r.update(what=f"(c) naive imread+per-frame ({args.naive_workers} thr), {label}, warm",
                     frames=n_of[path],
                     bytes=size_of(path), note="")
            if r["info"]:
                r["note"] = f"read {r['info']['read_s']:.1f} s + work {r['info']['work_s']:.1f} s"
            rows.append(r)
            if r["rc"] != 0:
                print(f"bench: naive failed (rc {r['rc']}):\n{r['stderr']}", file=sys.stderr)
            return r

        n_of = {big: n_big, half: n_half, seq: n_big}
        raw_w = raw(big, "BigTIFF", cold=False)
        raw_c = None if args.no_cold else raw(big, "BigTIFF", cold=True)
        if not args.no_sequence:
            raw(seq, "sequence", cold=False)
        an_w = analyze(big, "BigTIFF", cold=False)
        an_h = analyze(half, f"BigTIFF {n_half} frames", cold=False)
        if not args.no_sequence:
            analyze(seq, "sequence", cold=False)
        an_c = analyze(big, "BigTIFF", cold=True) if args.cold_analyze and not args.no_cold else None
        pairs = []
        if an_c is not None and raw_c is not None:
            pairs.append((raw_c, an_c))
            for _ in range(max(0, args.cold_pairs - 1)):
                # the disk of a virtual machine changes speed from minute to minute:
                # (a) and (b) measured one right after the other, several times
                a = raw(big, "BigTIFF", cold=True)
                b = analyze(big, "BigTIFF", cold=True)
                if a is not None and b is not None and not b.get("rc"):
                    pairs.append((a, b))
        nv = None if args.no_naive else naive(big, "BigTIFF")

        print_table(rows, raw_w, raw_c, an_w, an_c, an_h, nv, (n_big, h, w), pairs)
        th = run_measured([sys.executable, str(HERE), "_child", "theory", "0.35"])
        if th["rc"] == 0 and th["info"]:
            print(f"theory: existence diagram, 200 x 200 grid (tau_r/G, V0/c), nu = 0.35: "
                  f"{th['info']['grid_s']:.3f} s (best of 3; target < 1 s)")
        else:
            print(f"theory: existence diagram failed (rc {th['rc']}): {th['stderr'][-300:]}")
        if args.json:
            args.json.write_text(json.dumps(rows, indent=1, default=str))
    finally:
        if own_dir and not args.keep:
            shutil.rmtree(data, ignore_errors=True)
        elif args.keep:
            print(f"bench: data kept in {data}", file=sys.stderr)
        else:
            for p in data.glob("out_*"):
                shutil.rmtree(p, ignore_errors=True)
    return 0


def _read_summary(out: Path) -> dict:
    try:
        return json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return {}


def _stage_timings(summary: dict) -> dict:
    """Wall seconds per stage from a result's summary.json (``run.timings_s``), flattened."""
    run = summary.get("run", {}) if isinstance(summary, dict) else {}
    out = {}
    for k, v in (run.get("timings_s") or {}).items():
        if isinstance(v, dict):
            out.update({f"{k}.{kk}": vv for kk, vv in v.items() if isinstance(vv, (int, float))})
        elif isinstance(v, (int, float)):
            out[k] = v
    return out


def _fmt_mb(b):
    return f"{b / MB:,.0f}" if b else "-"


def print_table(rows, raw_w, raw_c, an_w, an_c, an_h, nv, shape, pairs=()):
    n, h, w = shape
    print(f"\nrecording {w} x {h} px x {n} frames uint16 = {n * h * w * 2 / 1e9:.2f} GB; "
          f"{os.cpu_count()} cores, load average now {os.getloadavg()[0]:.1f}")
    head = (f"{'run':<46} {'s':>7} {'frames/s':>9} {'MB/s':>7} {'cpu s':>7} {'MB/cpu-s':>8} "
            f"{'maxRSS MB':>9} {'anon MB':>8} {'file MB':>8} {'PSS MB':>7} {'load':>5}  note")
    print(head)
    print("-" * len(head))
    for r in rows:
        if "wall_s" not in r:
            print(f"{r['what']:<46} {'':>7} {'':>9} {'':>7} {'':>7} {'':>8} {'':>9} {'':>8} {'':>8} "
                  f"{'':>7} {'':>5}  {r['note']}")
            continue
        fps = r["frames"] / r["wall_s"]
        mbs = r["bytes"] / MB / r["wall_s"]
        note = r.get("note", "")
        if r.get("rc"):
            note = f"FAILED rc={r['rc']} " + note
        if r.get("n_waves") is not None:
            note = f"{r['n_waves']} waves " + note
        mbc = r["bytes"] / MB / r["cpu_s"] if r["cpu_s"] > 0 else float("nan")
        print(f"{r['what']:<46} {r['wall_s']:7.1f} {fps:9.0f} {mbs:7.0f} {r['cpu_s']:7.1f} {mbc:8.0f} "
              f"{_fmt_mb(r['maxrss_b']):>9} {_fmt_mb(r['peak_anon_b']):>8} "
              f"{_fmt_mb(r['peak_file_b']):>8} {_fmt_mb(r.get('peak_tree_pss_b', 0)):>7} "
              f"{r['load']:5.1f}  {note}")

    def thr(r):
        return r["bytes"] / r["wall_s"] if r and "wall_s" in r and not r.get("rc") else None

    print()
    if thr(an_w) and thr(raw_w):
        print(f"(b)/(a) throughput, warm cache: {thr(an_w) / thr(raw_w):.3f}   (target >= 0.5)")
    if len(pairs) > 1:
        q = [b["bytes"] / b["wall_s"] / (a["bytes"] / a["wall_s"]) for a, b in pairs]
        print(f"(b)/(a) throughput, cold cache: {float(np.median(q)):.3f}   (target >= 0.5; median of "
              f"{len(q)} pairs run in alternation, {min(q):.2f} to {max(q):.2f})")
    elif thr(an_c) and thr(raw_c):
        print(f"(b)/(a) throughput, cold cache: {thr(an_c) / thr(raw_c):.3f}   (target >= 0.5)")
    elif thr(an_w) and thr(raw_c):
        print(f"(b) warm / (a) cold (the disk's own speed): {thr(an_w) / thr(raw_c):.3f}")
    if thr(an_w) and thr(nv):
        print(f"speed-up of (b) over (c), warm: {nv['wall_s'] / an_w['wall_s']:.2f} x")
    if pairs:
        ratios = [b["bytes"] / b["wall_s"] / (a["bytes"] / a["wall_s"]) for a, b in pairs]
        print("(b)/(a) cold, run in alternation (the disk's speed drifts): "
              + ", ".join(f"{a['wall_s']:.1f} s / {b['wall_s']:.1f} s = {q:.2f}"
                          for (a, b), q in zip(pairs, ratios))
              + f"; median {float(np.median(ratios)):.2f}")
    if an_w and "maxrss_b" in an_w:
        print(f"peak RSS of (b): {an_w['maxrss_b'] / MB:.0f} MB (ru_maxrss, largest process), "
              f"{an_w['peak_anon_b'] / MB:.0f} MB anonymous; whole process tree "
              f"({an_w.get('n_procs', 1)} processes): {an_w.get('peak_tree_pss_b', 0) / MB:.0f} MB PSS "
              "(target <= 512 MB)"
              + (f"; (c): {nv['maxrss_b'] / MB:.0f} MB" if nv and "maxrss_b" in nv else ""))
    if thr(an_w) and thr(an_h):
        per_big = an_w["wall_s"] / an_w["frames"] * 1e3
        per_half = an_h["wall_s"] / an_h["frames"] * 1e3
        print(f"linearity: {an_h['frames']} frames {an_h['wall_s']:.1f} s, {an_w['frames']} frames "
              f"{an_w['wall_s']:.1f} s; time ratio {an_w['wall_s'] / an_h['wall_s']:.2f} for 2x frames "
              f"({per_half:.2f} vs {per_big:.2f} ms/frame)")
        # The cost of one more frame, fixed costs (start-up, mask model, figures) removed:
        # what a long recording converges to.
        d_frames = an_w["frames"] - an_h["frames"]
        d_s = an_w["wall_s"] - an_h["wall_s"]
        if d_frames > 0 and d_s > 0:
            d_bytes = an_w["bytes"] - an_h["bytes"]
            line = (f"marginal cost: {d_s / d_frames * 1e3:.2f} ms per extra frame = "
                    f"{d_frames / d_s:.0f} frames/s, {d_bytes / MB / d_s:.0f} MB/s")
            if thr(raw_c):
                line += f"; / (a) cold: {d_bytes / d_s / thr(raw_c):.3f}"
            if thr(raw_w):
                line += f", / (a) warm: {d_bytes / d_s / thr(raw_w):.3f}"
            print(line)
    for r in (an_w, an_h):
        if r and r.get("stages"):
            st = ", ".join(f"{k} {v:.2f}" for k, v in r["stages"].items())
            print(f"stages of {r['what']} (s): {st}")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "_child":
        sys.exit(child_main(sys.argv[2:]))
    sys.exit(main())
