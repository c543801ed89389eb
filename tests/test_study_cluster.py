"""Studies on Dask distributed: a real scheduler and two workers (separate processes, 127.0.0.1) equal serial runs."""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from dexmanip.distributed import run_study
from dexmanip.io.outputs import read_manifest
from dexmanip.io.studies import load_study, read_designs

MODELS = Path(__file__).resolve().parent.parent / "models"
S1 = MODELS / "grasps" / "paper_s1.yaml"
BIN = Path(sys.executable).parent
STARTUP_TIMEOUT = 60.0
VOLATILE = ("seconds", "cpu_seconds", "worker")


def _stop(proc: subprocess.Popen) -> None:
    """Terminate a process we started (and the worker processes its nanny spawned), bounded in time."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)  # its own session: the group holds only what it started
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


@pytest.fixture(scope="module")
def scheduler_address(tmp_path_factory):
    """A scheduler and two single-threaded workers, each its own process, on 127.0.0.1 only."""
    from dask.distributed import Client

    tmp = tmp_path_factory.mktemp("cluster")
    file = tmp / "scheduler.json"
    procs: list[subprocess.Popen] = []
    logs = []
    try:
        log = open(tmp / "scheduler.log", "w")
        logs.append(log)
        procs.append(
            subprocess.Popen(
                [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                 "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(file)],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
            )
        )  # fmt: skip
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while not file.is_file() or not file.read_text().strip():
            if time.monotonic() > deadline or procs[0].poll() is not None:
                pytest.fail(f"the scheduler did not start: {(tmp / 'scheduler.log').read_text()[-2000:]}")
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(2):
            log = open(tmp / f"worker{i}.log", "w")
            logs.append(log)
            procs.append(
                subprocess.Popen(
                    [str(BIN / "dask"), "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                     "--dashboard-address", "127.0.0.1:0", "--host", "127.0.0.1", "--death-timeout", "60"],
                    stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                )
            )  # fmt: skip
        with Client(address, timeout=STARTUP_TIMEOUT, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=STARTUP_TIMEOUT)
            workers = sorted(client.scheduler_info()["workers"])
        assert len(workers) == 2 and all(w.startswith("tcp://127.0.0.1:") for w in workers)
        yield address, workers
    finally:
        for proc in reversed(procs):  # workers first, then the scheduler
            _stop(proc)
        for log in logs:
            log.close()


def write_study(tmp_path):
    """8 tiny designs, one of them invalid (a xacro arg value xacro cannot evaluate)."""
    data = {
        "name": "cluster",
        "base": {
            "sweep": {
                "base": str(S1),
                "task_direction": [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
                "ik_restarts": 0,
                "regions": {
                    "c1": {"azimuth_deg": [170.0, 190.0], "elevation_deg": [-10.0, 10.0], "grid": [2, 2]},
                    "c3": {"azimuth_deg": [50.0, 70.0], "elevation_deg": [-10.0, 10.0], "grid": [2, 1]},
                },
            }
        },
        "top_k": 3,
        "variables": {"l2": {"values": [0.024, 0.028, 0.032, "x"], "units": "m"}, "l3": {"values": [0.02, 0.03]}},
    }
    path = tmp_path / "cluster.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def assert_same_table(a, b):
    assert a.column_names == b.column_names
    assert a.column("design").to_pylist() == list(range(a.num_rows))
    for name in a.column_names:
        if name in VOLATILE:
            continue
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        if a.schema.field(name).type == "double":
            np.testing.assert_array_equal(np.array(x, float), np.array(y, float), err_msg=name)  # NaN == NaN here
        else:
            assert x == y, name


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("serial")
    problem = load_study(write_study(tmp))
    return problem, run_study(problem, tmp / "out", workers=0, progress=False)


def test_the_cluster_table_equals_the_serial_run(scheduler_address, serial, tmp_path):
    address, workers = scheduler_address
    problem, reference = serial
    statuses = reference.status.tolist()
    assert statuses.count("invalid") == 2 and statuses.count("ok") >= 4  # the invalid arg value, the rest solved
    result = run_study(problem, tmp_path / "out", scheduler=address, progress=False)
    assert result.scheduler == address and result.workers == 2 and result.ran == 8
    assert_same_table(result.table, reference.table)
    assert_same_table(read_designs(tmp_path / "out"), reference.table)
    assert set(result.table.column("worker").to_pylist()) <= set(workers)  # every design ran on a worker
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["top"] == reference.summary["top"]
    top = sorted(p.name for p in result.files if p.suffix == ".yaml")
    assert top == ["cluster_top01.yaml", "cluster_top02.yaml", "cluster_top03.yaml"]
    for name in top:
        assert (tmp_path / "out" / name).read_text() == (reference.out_dir / name).read_text()


def test_an_interrupted_cluster_run_resumes_on_the_cluster(scheduler_address, serial, tmp_path):
    address, _ = scheduler_address
    problem, reference = serial
    out = tmp_path / "out"
    seen: list[int] = []

    def stop_after_two(row):
        seen.append(row["design"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_study(problem, out, scheduler=address, progress=False, partition_rows=1, on_design=stop_after_two)
    assert not read_manifest(out).complete
    assert read_designs(out).column("design").to_pylist() == sorted(seen)
    ran: list[int] = []
    result = run_study(problem, out, scheduler=address, progress=False, on_design=lambda r: ran.append(r["design"]))
    assert sorted(ran) == sorted(set(range(8)) - set(seen)) and result.resumed == 2
    assert_same_table(result.table, reference.table)
    assert read_manifest(out).complete


def test_a_local_cluster_of_two_workers_equals_the_serial_run(serial, tmp_path, capfd):
    problem, reference = serial
    result = run_study(problem, tmp_path / "out", workers=2, progress=True)
    assert result.workers == 2 and result.scheduler.startswith("tcp://127.0.0.1:")
    assert_same_table(result.table, reference.table)
    err = capfd.readouterr().err
    assert "local cluster of 2 worker processes at tcp://127.0.0.1:" in err
    assert re.search(r"; dashboard: http://127\.0\.0\.1:\d+/status", err)  # bokeh serves it, on this machine only
    assert "8/8" in err  # the progress bar, on stderr


def test_an_unreachable_scheduler_is_one_clear_error(serial, tmp_path, monkeypatch):
    import socket

    from dexmanip import distributed
    from dexmanip.errors import ConfigurationError

    monkeypatch.setattr(distributed, "CONNECT_TIMEOUT", 2.0)
    problem, _ = serial
    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(ConfigurationError, match="cannot connect to the Dask scheduler"):
        run_study(problem, tmp_path / "out", scheduler=f"tcp://127.0.0.1:{port}", progress=False)
    assert time.monotonic() - t0 < 20
    assert not (tmp_path / "out" / "designs").exists()


# ---------------------------------------------------------------------- big sweeps on the cluster
SWEEP_ARRAYS = (
    "point_indices", "status_code", "ik_residual", "penetration", "task_values", "score", "maximum",
    "max_axis", "minimum", "min_axis", "isotropy", "reachable_dim", "rank",
)  # fmt: skip


def write_sweep_file(tmp_path):
    """A sweep of the built-in hand with unreachable and ok candidates and two task directions."""
    data = {
        "name": "cluster_sweep",
        "base": str(S1),
        "task_direction": [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        "ik_restarts": 1,
        "top_k": 3,
        "regions": {
            "c1": {"azimuth_deg": [150.0, 210.0], "elevation_deg": [-60.0, 60.0], "grid": [4, 5]},
            "c2": {"azimuth_deg": [280.0, 320.0], "elevation_deg": [-30.0, 30.0], "samples": 7},
            "c3": {"azimuth_deg": [40.0, 80.0], "elevation_deg": [-30.0, 30.0], "grid": [3, 3]},
        },
    }
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_a_sweep_on_the_cluster_equals_the_serial_run(scheduler_address, tmp_path):
    """Both stages on two worker processes (IK tasks of 4 tuples, metric chunks of 1024): the serial table."""
    from dexmanip.api import sweep
    from dexmanip.distributed import DaskCluster, SweepRecipe, sweep_digest, sweep_recipe
    from dexmanip.io.sweeps import load_sweep
    from dexmanip.studies.sweep import solve_sweep

    address, _ = scheduler_address
    file = write_sweep_file(tmp_path)
    reference = sweep(file)
    statuses = set(reference.status.tolist())
    assert {"ok", "unreachable"} <= statuses and len(reference) == 20 * 7 * 9
    problem = load_sweep(file)
    with DaskCluster(address, None) as cluster:
        result = solve_sweep(
            problem,
            executor=cluster,
            source=SweepRecipe(sweep_recipe(file), sweep_digest(problem)),
            group_task_size=4,
            chunk_size=128,
        )
    for name in SWEEP_ARRAYS:
        np.testing.assert_array_equal(getattr(result, name), getattr(reference, name), err_msg=name)
    assert [result.reason(i) for i in range(len(result))] == [reference.reason(i) for i in range(len(reference))]
    via_api = sweep(file, scheduler=address)
    np.testing.assert_array_equal(via_api.score, reference.score)


def test_dexmanip_sweep_with_two_local_workers_writes_the_serial_table(tmp_path):
    import pyarrow.parquet as pq
    import pyarrow.types as pa_types

    file = write_sweep_file(tmp_path)
    cmd = [sys.executable, "-m", "dexmanip.cli", "sweep", str(file), "--no-progress"]
    serial = subprocess.run([*cmd, "-o", str(tmp_path / "serial")], capture_output=True, text=True, timeout=300)
    assert serial.returncode == 0, serial.stderr
    dask = subprocess.run(
        [*cmd, "-o", str(tmp_path / "dask"), "--workers", "2"], capture_output=True, text=True, timeout=300
    )
    assert dask.returncode == 0, dask.stderr
    a = pq.read_table(tmp_path / "serial" / "candidates.parquet")
    b = pq.read_table(tmp_path / "dask" / "candidates.parquet")
    assert a.num_rows == 20 * 7 * 9 and a.schema.equals(b.schema)
    for name in a.column_names:  # NaN == NaN here (pyarrow's equals says NaN != NaN)
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        if pa_types.is_floating(a.schema.field(name).type):
            np.testing.assert_array_equal(np.array(x, float), np.array(y, float), err_msg=name)
        else:
            assert x == y, name
    for name in ("cluster_sweep_top01.yaml", "cluster_sweep_top03.yaml"):
        assert (tmp_path / "serial" / name).read_text() == (tmp_path / "dask" / name).read_text()


def test_a_sweep_on_dask_needs_its_file(tmp_path):
    from dexmanip.api import sweep
    from dexmanip.errors import ConfigurationError
    from dexmanip.io.sweeps import load_sweep

    problem = load_sweep(write_sweep_file(tmp_path))
    with pytest.raises(ConfigurationError, match="needs its sweep file"):
        sweep(problem, workers=2)


@pytest.mark.parametrize("command", ["sweep", "study"])
def test_a_malformed_scheduler_address_is_one_line_and_quick(command, tmp_path):
    file = write_sweep_file(tmp_path) if command == "sweep" else write_study(tmp_path)
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "dexmanip.cli", command, str(file), "--scheduler", "not an address", "-o",
         str(tmp_path / "out"), "--no-progress"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "dexmanip: error: not a Dask scheduler address: 'not an address' (missing port number in address "
        "'not an address'); expected tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786"
    ]
    assert time.monotonic() - t0 < 30  # no client left to time out at exit


def test_too_many_local_workers_is_refused_before_any_starts(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "dexmanip.cli", "sweep", str(write_sweep_file(tmp_path)), "--workers", "10000",
         "-o", str(tmp_path / "out"), "--no-progress"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    [line] = proc.stderr.strip().splitlines()
    assert line.startswith(f"dexmanip: error: 10000 local workers on {os.cpu_count()} CPUs: at most ")
    assert not (tmp_path / "out").exists()


def test_a_port_where_no_dask_scheduler_answers_is_one_line(tmp_path, monkeypatch):
    """An HTTP server on the port: Dask's client would wait for ever; the identity probe gives up in time."""
    import asyncio
    import http.server
    import threading

    from dexmanip import distributed
    from dexmanip.errors import ConfigurationError

    monkeypatch.setattr(distributed, "CONNECT_TIMEOUT", 2.0)
    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        t0 = time.monotonic()
        with pytest.raises(ConfigurationError, match=r"cannot connect to the Dask scheduler at tcp://127\.0\.0\.1:"):
            with distributed.DaskCluster(f"tcp://127.0.0.1:{server.server_address[1]}", None):
                pass
        assert time.monotonic() - t0 < 15

        async def inside_a_running_loop() -> None:  # as in a Jupyter notebook
            distributed.DaskCluster(f"tcp://127.0.0.1:{server.server_address[1]}", None).__enter__()

        with pytest.raises(ConfigurationError, match="no Dask scheduler answered within 2 s"):
            asyncio.run(inside_a_running_loop())
    finally:
        server.shutdown()
    with pytest.raises(ConfigurationError, match="tcp:// only"):
        distributed.DaskCluster("tls://127.0.0.1:8786", None).__enter__()


def test_ctrl_c_on_a_sweep_with_local_workers_is_one_line_and_exit_130(tmp_path):
    """Ctrl-C in a terminal signals the whole foreground group, the worker processes too: they ignore it
    (they would each print a KeyboardInterrupt traceback), this process closes the cluster."""
    import pty
    import select

    master, slave = pty.openpty()  # a terminal, so that the command prints its cluster line and bars
    cmd = [sys.executable, "-m", "dexmanip.cli", "sweep", str(MODELS / "sweeps" / "shadow_sphere.yaml")]
    proc = subprocess.Popen(
        [*cmd, "--workers", "2", "-o", str(tmp_path / "out")],
        stdin=slave, stdout=slave, stderr=slave, start_new_session=True, close_fds=True,
    )  # fmt: skip
    os.close(slave)
    seen, deadline = b"", time.monotonic() + 120
    try:
        while b"on a local cluster of 2 worker processes" not in seen and time.monotonic() < deadline:
            if select.select([master], [], [], 1.0)[0]:
                seen += os.read(master, 65536)
        assert b"on a local cluster" in seen, seen.decode(errors="replace")
        time.sleep(1.0)  # the workers are solving the IK
        assert proc.poll() is None, "the sweep ended before the interrupt"
        os.killpg(proc.pid, signal.SIGINT)  # what the terminal does on Ctrl-C
        while proc.poll() is None and time.monotonic() < deadline:
            if select.select([master], [], [], 0.5)[0]:
                try:
                    seen += os.read(master, 65536)
                except OSError:  # the terminal closed
                    break
        proc.wait(timeout=30)
        with contextlib.suppress(OSError):
            while select.select([master], [], [], 0.2)[0]:
                chunk = os.read(master, 65536)
                if not chunk:
                    break
                seen += chunk
    finally:
        os.close(master)
        _stop(proc)
    text = seen.decode(errors="replace")
    assert proc.returncode == 130, text
    assert "dexmanip: interrupted" in text and "Traceback" not in text and "KeyboardInterrupt" not in text, text
