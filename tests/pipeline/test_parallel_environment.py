"""pipeline.parallel and the machine: workers die with their parent; a low address-space
limit is refused or survived, never a hang (issue 12: M4, M8).
"""
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

from pipeline import parallel

REPO = Path(__file__).resolve().parents[2]

_PARENT = """
import os, sys, time
sys.path.insert(0, {repo!r})
from pipeline.parallel import parallel_map
folder = {folder!r}
def task(i):
    with open(os.path.join(folder, f"{{os.getpid()}}.pid"), "w") as fh:
        fh.write("alive")
    time.sleep(120)
    return i
parallel_map(task, 4, workers=2, processes=True)
"""


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped by a container's init, is not)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            state = fh.read().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def test_workers_do_not_outlive_a_sigkilled_parent(tmp_path):
    """M4: SIGKILL the parent while its two workers run; neither may be alive 5 s later."""
    import multiprocessing as mp

    # the project's platform (Linux, fork): the workers are processes here, not threads
    assert sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()
    env = {k: v for k, v in os.environ.items() if k != "DETWAVE_PARALLEL"}
    proc = subprocess.Popen([sys.executable, "-c", _PARENT.format(repo=str(REPO), folder=str(tmp_path))],
                            env=env, start_new_session=True, stderr=subprocess.PIPE)
    pids: list[int] = []
    try:
        deadline = time.monotonic() + 60
        while len(pids) < 2 and time.monotonic() < deadline:
            pids = [int(p.stem) for p in tmp_path.glob("*.pid")]
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.05)
        assert len(pids) == 2, "the workers never started"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        t0 = time.monotonic()
        while any(_alive(p) for p in pids) and time.monotonic() - t0 < 5.0:
            time.sleep(0.05)
        survivors = [p for p in pids if _alive(p)]
        assert not survivors, f"workers {survivors} outlived their parent by 5 s"
    finally:
        for p in pids:     # never leave them behind, even when the test fails
            if _alive(p):
                os.kill(p, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()


def _limited(code: str, limit_mib: int, timeout: float = 120):
    def preexec():
        resource.setrlimit(resource.RLIMIT_AS, (limit_mib << 20, resource.RLIM_INFINITY))

    env = {k: v for k, v in os.environ.items() if k not in parallel.THREAD_ENV}
    env["PYTHONPATH"] = str(REPO)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          preexec_fn=preexec, timeout=timeout)


def test_address_space_below_the_minimum_is_one_line_at_once():
    """M8: under 'ulimit -v' 550 MB the command used to hang at 100 % CPU in scipy's import."""
    t0 = time.monotonic()
    res = _limited("import sys; from pipeline.cli import main; sys.exit(main(['analyze', 'x', '--out', 'y']))",
                   550)
    assert time.monotonic() - t0 < 30      # a refusal before any heavy import: seconds, not a hang
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("detwave: error: ulimit -v: the address-space limit is 550 MiB")
    assert f"at least {parallel.MIN_ADDRESS_SPACE_BYTES >> 20} MiB" in lines[0]


def test_under_a_limit_blas_is_capped_before_numpy_loads():
    code = ("import os; from pipeline.parallel import limit_threads_for_address_space as f; "
            "print(f() >> 20, os.environ['OPENBLAS_NUM_THREADS'], os.environ['OMP_NUM_THREADS']); "
            "import numpy, scipy.linalg; print(numpy.linalg.solve([[2.0]], [4.0])[0])")
    res = _limited(code, parallel.MIN_ADDRESS_SPACE_BYTES >> 20)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == [str(parallel.MIN_ADDRESS_SPACE_BYTES >> 20), "1", "1", "2.0"]
    # without a limit nothing is changed
    res = subprocess.run([sys.executable, "-c", "import os; from pipeline.parallel import "
                          "limit_threads_for_address_space as f; print(f(), 'OPENBLAS_NUM_THREADS' in os.environ)"],
                         capture_output=True, text=True,
                         env={**{k: v for k, v in os.environ.items() if k not in parallel.THREAD_ENV},
                              "PYTHONPATH": str(REPO)})
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft == resource.RLIM_INFINITY:
        assert res.stdout.split() == ["None", "False"], res.stderr


def test_a_killed_worker_is_named():
    """L1: a worker killed mid-task (as by the OOM killer) is a ResourceError naming --workers.
    Run in a fresh interpreter with forked workers (DETWAVE_PARALLEL unset): a SIGKILL there
    cannot hit the test process."""
    code = ("import os, signal, sys; sys.path.insert(0, %r)\n"
            "from pipeline.parallel import parallel_map\n"
            "from pipeline.errors import ResourceError\n"
            "def task(i):\n"
            "    if i == 1: os.kill(os.getpid(), signal.SIGKILL)\n"
            "    return i\n"
            "try:\n"
            "    parallel_map(task, 4, workers=2, processes=True)\n"
            "except ResourceError as exc: print(type(exc).__name__, exc)\n" % str(REPO))
    env = {k: v for k, v in os.environ.items() if k != "DETWAVE_PARALLEL"}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert res.stdout.startswith("ResourceError --workers: a worker process died"), res.stdout + res.stderr
    assert "--workers 1" in res.stdout
