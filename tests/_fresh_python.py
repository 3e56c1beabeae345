"""Run a snippet in a fresh interpreter with a time limit (for tests of hangs after fork)."""
import os
import signal
import subprocess
import sys

import pytest


def run_fresh_python(code: str, what: str, timeout: float = 60.0) -> str:
    """Run ``code`` in a new interpreter (its own session, ``DETWAVE_PARALLEL`` unset);
    fail the test if it hangs (then the interpreter and its forked children are killed)
    or exits non-zero; return its stdout."""
    env = {k: v for k, v in os.environ.items() if k != "DETWAVE_PARALLEL"}
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"{what} hung after OpenCV had started its threads")
    assert proc.returncode == 0, stderr
    return stdout
