"""Test-suite settings shared by every test module."""
import os
import sys
from pathlib import Path

from hypothesis import settings

# CI runs the same examples every time (a red CI is then reproducible); locally,
# hypothesis keeps exploring new ones. Long fuzzing lives in scripts/fuzz_long.py.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

# Test modules live in folders that mirror the package (tests/pipeline/waves/...);
# the shared helpers (train_render, _fake_measurement, ...) stay in tests/ and are
# imported by name from any of them.
sys.path.insert(0, str(Path(__file__).resolve().parent))
