"""Write or check the stored outputs in tests/golden/ (trackpy's reproducibility files).

    python scripts/golden.py write     # after an intended change of the outputs
    python scripts/golden.py check     # after a refactor: byte identity, file by file

The cases are the three bundled samples and one generated bench recording (a
'+' train rendered by ``detwave synth`` with a fixed seed). For each case the
tabular outputs are stored as they are written, and each space–time diagram as
its shape and sha256. ``check`` reports, per file, whether the new output is
byte-identical to the stored one; tests/test_golden.py compares the same files
with tolerances, so that the suite still passes on other dependency versions.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"
TABLES = ("waves.csv", "bands.csv", "tracks.csv", "slip_profiles.csv")
# summary.json keys that describe the run rather than the result.
VOLATILE_SUMMARY_KEYS = ("provenance", "run", "files")
BENCH_SYNTH_ARGS = (
    "--branch", "+", "--c-mm-s", "60", "--dx-um", "40", "--v0-mm-s", "5",
    "--frames", "360", "--width", "320", "--height", "64", "--period-ms", "8",
    "--seed", "11", "--shear-force", "--quiet",
)
SAMPLES = ("plus_wave", "minus_wave", "no_wave")


def _detwave(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "pipeline", *args], check=True, cwd=ROOT)


def make_bench_recording(folder: Path) -> Path:
    """Render the bench recording into ``folder`` (deterministic: fixed seed)."""
    _detwave("synth", str(folder), "--force", *BENCH_SYNTH_ARGS)
    return folder


def stable_summary(summary: dict, source: Path) -> dict:
    """summary.json without the keys that change from run to run.

    Paths below the input folder are written relative to it, as ``<input>/...``.
    """
    prefix = str(source)

    def relative(value):
        if isinstance(value, dict):
            return {k: relative(v) for k, v in value.items()}
        if isinstance(value, list):
            return [relative(v) for v in value]
        if isinstance(value, str) and value.startswith(prefix):
            return "<input>" + value[len(prefix):]
        return value

    return relative({k: v for k, v in summary.items() if k not in VOLATILE_SUMMARY_KEYS})


def diagram_digests(result: Path) -> dict:
    """Each exported space–time TIFF: shape, dtype, sha256 of its pixels, and
    the means of an 8 × 8 grid of blocks (what a tolerance test can compare)."""
    import numpy as np
    import tifffile

    out = {}
    for tif in sorted((result / "spacetime").glob("*.tif")):
        data = tifffile.imread(tif)
        rows = np.array_split(np.asarray(data, dtype=np.float64), 8, axis=0)
        blocks = [[float(np.nanmean(b)) if b.size else None
                   for b in np.array_split(r, 8, axis=1)] for r in rows]
        out[tif.name] = {"shape": list(data.shape), "dtype": str(data.dtype),
                         "sha256": hashlib.sha256(data.tobytes()).hexdigest(),
                         "block_means": blocks}
    return out


def run_case(name: str, work: Path) -> tuple[Path, Path]:
    """Analyse one golden case into ``work/name``; return (input, result folder)."""
    if name == "bench":
        source = make_bench_recording(work / "bench_recording")
    else:
        source = ROOT / "sample_data" / name
    result = work / name
    _detwave("analyze", str(source), "-o", str(result), "--force", "--quiet",
             "--figure-format", "png", "--dpi", "40")
    return source, result


def stored_files(source: Path, result: Path) -> dict[str, bytes]:
    """The bytes golden/ keeps for one result folder."""
    files = {t: (result / t).read_bytes() for t in TABLES if (result / t).exists()}
    summary = json.loads((result / "summary.json").read_text())
    files["summary.json"] = (json.dumps(stable_summary(summary, source), indent=1, sort_keys=True) + "\n").encode()
    files["spacetime.json"] = (json.dumps(diagram_digests(result), indent=1) + "\n").encode()
    return files


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=("write", "check"))
    ap.add_argument("--only", nargs="*", default=None, help="case names (default: all)")
    args = ap.parse_args(argv)
    cases = args.only or (*SAMPLES, "bench")
    differing = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name in cases:
            files = stored_files(*run_case(name, Path(tmp)))
            target = GOLDEN / name
            if args.action == "write":
                if target.exists():
                    shutil.rmtree(target)
                target.mkdir(parents=True)
                for fname, data in files.items():
                    (target / fname).write_bytes(data)
                print(f"{name}: wrote {', '.join(sorted(files))}")
                continue
            for fname, data in sorted(files.items()):
                old = target / fname
                same = old.exists() and old.read_bytes() == data
                differing += not same
                print(f"{name}/{fname}: {'identical' if same else 'DIFFERS'}")
            for old in sorted(target.glob("*")):
                if old.name not in files:
                    differing += 1
                    print(f"{name}/{old.name}: MISSING from the new output")
    if args.action == "check":
        print("all outputs byte-identical" if not differing else f"{differing} file(s) differ")
    return 1 if differing else 0


if __name__ == "__main__":
    raise SystemExit(main())
