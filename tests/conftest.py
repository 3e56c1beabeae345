"""Test-suite settings shared by every test module."""
import os

from hypothesis import settings

# CI runs the same examples every time (a red CI is then reproducible); locally,
# hypothesis keeps exploring new ones. Long fuzzing lives in scripts/fuzz_long.py.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")
