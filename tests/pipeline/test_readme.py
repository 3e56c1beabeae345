"""The README's Python API example runs as written (after Quick start 1 made results/plus_wave)."""
from __future__ import annotations

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_readme_api_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"## Python API\s+```python\n(.*?)```", text, re.S).group(1)
    os.symlink(ROOT / "sample_data", tmp_path / "sample_data")
    (tmp_path / "results" / "plus_wave").mkdir(parents=True)      # what Quick start 1 leaves
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)          # noqa: S102 - our own documentation
    assert (tmp_path / "results" / "plus_wave_api" / "summary.json").is_file()
    assert namespace["band"].shape[1] == 10
