"""dexmanip.sandbox's zygote: one sandbox process per caller, a forked worker per expansion.

- Loads from several threads share the one zygote; the caller gains no child process and one file
  descriptor only (the zygote's socket, not inherited by programs it runs).
- A zygote that died is replaced at the next load; a process forked from the caller (even while another
  thread held the sandbox's lock) starts its own and leaves the parent's alone.
- The zygote ends with its caller, however the caller ends, even when a process the caller forked lives on.
- The budgets are the worker's: a worker over its time or memory budget is one line and the zygote serves
  the next load; a worker (or the zygote) that cannot start is one line too.
- A caller's own alarm that raises mid-load ends the load (and the zygote); a socket the caller closed is
  replaced, and the file the caller put at its number is left alone.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from conftest import MODELS

import dexmanip
from dexmanip import sandbox
from dexmanip.errors import ModelLoadError
from dexmanip.hand import ModelPolicy, using_policy

ROBOT = '<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="base"/>{}</robot>'


@pytest.fixture
def xacro_hand(tmp_path: Path) -> Path:
    """The three-finger hand as a model file (so expanded in the sandbox, uncached)."""
    path = tmp_path / "hand.urdf.xacro"
    shutil.copy(MODELS / "three_finger_hand.urdf.xacro", path)
    return path


def _gone(pid: int, seconds: float = 20.0) -> bool:
    """Whether process ``pid`` ends (or is only a zombie) within ``seconds``."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().rpartition(")")[2].split()[0] in ("Z", "X"):
                    return True
        except FileNotFoundError:
            return True
        time.sleep(0.05)
    return False


def _no_children() -> bool:
    try:
        os.waitpid(-1, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


def _fds() -> set[int]:
    """The caller's open file descriptors (probed: listing /proc/self/fd would open one more)."""
    found = set()
    for fd in range(1024):
        try:
            os.fstat(fd)
        except OSError:
            continue
        found.add(fd)
    return found


def test_threads_share_one_zygote_and_the_caller_gains_no_child_and_one_fd(xacro_hand):
    sandbox._ZYGOTE.stop()
    before = _fds()
    dexmanip.load_hand(xacro_hand, cache=False)
    pid = sandbox._ZYGOTE.pid
    results: list[int] = []
    errors: list[BaseException] = []

    def load() -> None:
        try:
            results.append(dexmanip.load_hand(xacro_hand, cache=False).model.nq)
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=load) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and results == [9] * 6
    assert sandbox._ZYGOTE.pid == pid and pid != os.getpid()
    assert _no_children()  # the zygote is not the caller's child: nothing for os.wait() or SIGCHLD
    sock = sandbox._ZYGOTE.sock
    assert sock is not None and not sock.get_inheritable()
    assert _fds() - before == {sock.fileno()}
    sandbox._ZYGOTE.stop()
    assert _fds() == before and _gone(pid)


def test_a_dead_zygote_is_replaced(xacro_hand):
    dexmanip.load_hand(xacro_hand, cache=False)
    old = sandbox._ZYGOTE.pid
    os.kill(old, signal.SIGKILL)
    assert _gone(old)
    assert dexmanip.load_hand(xacro_hand, cache=False).model.nq == 9
    assert sandbox._ZYGOTE.pid not in (0, old)


def test_a_forked_caller_starts_its_own_zygote_even_with_the_lock_held(xacro_hand):
    dexmanip.load_hand(xacro_hand, cache=False)
    parents = sandbox._ZYGOTE.pid
    held, release = threading.Event(), threading.Event()

    def hold() -> None:
        with sandbox._ZYGOTE.lock:
            held.set()
            release.wait()

    holder = threading.Thread(target=hold)
    holder.start()
    held.wait()
    r, w = os.pipe()
    child = os.fork()
    if child == 0:  # the forked caller: report on the pipe, never return into pytest
        signal.signal(signal.SIGALRM, lambda *_: os._exit(3))
        signal.alarm(120)
        try:
            dropped = sandbox._ZYGOTE.sock is None
            nq = dexmanip.load_hand(xacro_hand, cache=False).model.nq
            report = {"dropped": dropped, "nq": nq, "zygote": sandbox._ZYGOTE.pid}
        except BaseException as exc:
            report = {"error": repr(exc)}
        os.write(w, json.dumps(report).encode())
        os._exit(0)
    os.close(w)
    release.set()
    holder.join()
    with os.fdopen(r, "rb") as fh:
        report = json.loads(fh.read() or b"{}")
    os.waitpid(child, 0)
    assert report.get("dropped") and report.get("nq") == 9, report
    assert report["zygote"] not in (0, parents)
    assert _gone(report["zygote"])  # the child's zygote ended with it
    assert dexmanip.load_hand(xacro_hand, cache=False).model.nq == 9
    assert sandbox._ZYGOTE.pid == parents  # the parent's zygote was untouched


CALLER = textwrap.dedent(
    """
    import os, signal, sys, time
    import dexmanip
    from dexmanip import sandbox
    dexmanip.load_hand(sys.argv[1], cache=False)
    kept = os.fork()  # a process of the caller's that lives on must not keep the zygote alive
    if kept == 0:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.dup2(null, 2)
        time.sleep(60)
        os._exit(0)
    print(sandbox._ZYGOTE.pid, kept, flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_the_zygote_ends_with_its_caller_even_killed(xacro_hand):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    proc = subprocess.run(
        [sys.executable, "-c", CALLER, str(xacro_hand)], capture_output=True, text=True, timeout=120, env=env
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    zygote, kept = (int(v) for v in proc.stdout.split())
    try:
        assert _gone(zygote)
    finally:
        os.kill(kept, signal.SIGKILL)


def test_budgets_are_the_workers_and_the_zygote_serves_on(xacro_hand, tmp_path):
    before = resource.getrlimit(resource.RLIMIT_AS), signal.getsignal(signal.SIGALRM)
    dexmanip.load_hand(xacro_hand, cache=False)
    zygote = sandbox._ZYGOTE.pid
    slow = tmp_path / "slow.urdf.xacro"
    slow.write_text(ROBOT.format('<link name="tip_${9**9**9}"/>'))
    start = time.monotonic()
    with using_policy(ModelPolicy(xacro_seconds=0.5)), pytest.raises(ModelLoadError) as late:
        dexmanip.load_hand(slow, cache=False)
    assert time.monotonic() - start < 10 and "took longer than 0.5 s" in str(late.value)
    big = tmp_path / "big.urdf.xacro"
    big.write_text(ROBOT.format("<link name=\"tip_${len('a'*10**10)}\"/>"))
    with pytest.raises(ModelLoadError, match="needed more than 2 GiB of memory") as memory:
        dexmanip.load_hand(big, cache=False)
    assert "\n" not in str(late.value) + str(memory.value)
    assert (resource.getrlimit(resource.RLIMIT_AS), signal.getsignal(signal.SIGALRM)) == before
    assert dexmanip.load_hand(xacro_hand, cache=False).model.nq == 9
    assert sandbox._ZYGOTE.pid == zygote  # the workers were ended, not the zygote


def test_a_worker_that_cannot_start_is_one_line(xacro_hand):
    dexmanip.load_hand(xacro_hand, cache=False)
    zygote = sandbox._ZYGOTE.pid
    open_fds = len(os.listdir(f"/proc/{zygote}/fd"))
    resource.prlimit(zygote, resource.RLIMIT_NOFILE, (open_fds, open_fds))  # no room for the worker's pipes
    try:
        with pytest.raises(ModelLoadError) as info:
            dexmanip.load_hand(xacro_hand, cache=False)
    finally:
        sandbox._ZYGOTE.stop()
    message = str(info.value)
    assert "\n" not in message and message.startswith(str(xacro_hand))
    assert "no worker process could start" in message and "Too many open files" in message
    assert dexmanip.load_hand(xacro_hand, cache=False).model.nq == 9  # a new zygote


def test_a_sandbox_that_cannot_start_is_one_line(xacro_hand, monkeypatch):
    sandbox._ZYGOTE.stop()
    monkeypatch.setattr(sys, "executable", str(xacro_hand.parent / "no-such-python"))
    with pytest.raises(ModelLoadError) as info:
        dexmanip.load_hand(xacro_hand, cache=False)
    message = str(info.value)
    assert "\n" not in message and "could not start: No such file or directory" in message
    assert sandbox._ZYGOTE.sock is None and sandbox._ZYGOTE.pid == 0


class _CallerTimeout(Exception):
    pass


def test_a_callers_alarm_that_raises_mid_load_ends_the_load_and_the_next_load_works(xacro_hand, tmp_path):
    dexmanip.load_hand(xacro_hand, cache=False)
    zygote = sandbox._ZYGOTE.pid
    slow = tmp_path / "slow.urdf.xacro"
    slow.write_text(ROBOT.format('<link name="tip_${9**9**9}"/>'))

    def timeout(signum: int, frame: object) -> None:
        raise _CallerTimeout

    previous = signal.signal(signal.SIGALRM, timeout)
    start = time.monotonic()
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.3)
        with using_policy(ModelPolicy(xacro_seconds=20)), pytest.raises(_CallerTimeout):
            dexmanip.load_hand(slow, cache=False)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert time.monotonic() - start < 5  # the caller's own timer, not the 20 s budget
    assert _gone(zygote)  # the interrupted zygote and its worker were ended
    assert dexmanip.load_hand(xacro_hand, cache=False).model.nq == 9


def test_a_socket_the_caller_closed_is_replaced_and_its_number_left_alone(xacro_hand, tmp_path):
    dexmanip.load_hand(xacro_hand, cache=False)
    sock = sandbox._ZYGOTE.sock
    assert sock is not None
    number, zygote = sock.fileno(), sandbox._ZYGOTE.pid
    mine = os.open(tmp_path / "callers.txt", os.O_RDWR | os.O_CREAT)
    os.dup2(mine, number)  # closed (as a daemonising caller's os.closerange would), now a file of the caller's
    os.close(mine)
    try:
        assert dexmanip.load_hand(xacro_hand, cache=False).model.nq == 9
        assert sandbox._ZYGOTE.pid not in (0, zygote) and _gone(zygote)
        assert os.fstat(number).st_ino == os.stat(tmp_path / "callers.txt").st_ino
        assert (tmp_path / "callers.txt").read_bytes() == b""  # nothing was sent to it
    finally:
        os.close(number)


def test_a_prestarted_zygote_serves_the_next_load_and_leaves_no_child(xacro_hand):
    sandbox._ZYGOTE.stop()
    sandbox.prestart("xacro")
    sandbox.prestart("xacro")  # a second call finds it launched: still one zygote
    launched = sandbox._ZYGOTE.group
    assert launched and sandbox._ZYGOTE.pid == 0  # launched, not yet waited for
    assert dexmanip.load_hand(xacro_hand, cache=False).model.nq == 9
    assert sandbox._ZYGOTE.group == launched and sandbox._ZYGOTE.pid > 0  # the same one served the load
    assert _no_children()
    sandbox._ZYGOTE.stop()
    sandbox.prestart("mjcf")
    sandbox._ZYGOTE.stop()  # launched and never used: its launcher is reaped, the zygote ends
    assert _no_children()
    assert dexmanip.load_hand(xacro_hand, cache=False).model.nq == 9  # a new one at the next load
