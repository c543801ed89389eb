"""dexmanip.sandbox: untrusted expansion in a child process; the caller's process is never touched.

- Loading a xacro, an MJCF and a URDF hand (uncached, the sandbox's zygote started by the first) leaves the
  caller's address-space limit, SIGALRM handler, real timer and file descriptor 2 as they were, seen from
  another thread while the loads run; a pending ``signal.alarm`` survives.
- An untrusted xacro file reads nothing outside its folder, its parent and the package folders, whatever
  the spelling (aliases, Unicode folding, character references, python expressions, includes), and no
  environment variable: each attempt is one line that does not contain what it tried to read.
"""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import MODELS

import dexmanip
from dexmanip import sandbox
from dexmanip.errors import ModelLoadError
from dexmanip.hand import ModelPolicy, using_policy
from dexmanip.hand.cache import HandCache

SECRET = "s3cr3t-0f-the-user"
HEAD = '<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="base"/>'
JOINT = (
    '<link name="tip"/><joint name="j" type="revolute"><parent link="base"/><child link="tip"/>'
    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    '<link name="pad"/><joint name="f" type="fixed"><parent link="tip"/><child link="pad"/>'
    '<origin xyz="0.05 0 0"/></joint></robot>'
)


# ---------------------------------------------------------------------------- no process-wide side effects
def _process_state() -> tuple[object, ...]:
    return resource.getrlimit(resource.RLIMIT_AS), signal.getsignal(signal.SIGALRM), os.fstat(2).st_ino


def test_loading_hands_leaves_the_callers_process_alone(tmp_path):
    xacro_hand = tmp_path / "hand.urdf.xacro"  # a model file, not the built-in hand: expanded uncached
    shutil.copy(MODELS / "three_finger_hand.urdf.xacro", xacro_hand)
    urdf_hand = tmp_path / "hand.urdf"
    urdf_hand.write_text(HEAD + JOINT)
    fired: list[int] = []
    previous = signal.signal(signal.SIGALRM, lambda signum, frame: fired.append(signum))
    signal.alarm(600)
    before = _process_state()
    states: set[tuple[object, ...]] = set()
    timers: list[float] = []
    stop = threading.Event()

    def poll() -> None:
        while not stop.is_set():
            states.add(_process_state())
            timers.append(signal.getitimer(signal.ITIMER_REAL)[0])
            time.sleep(0.0005)

    watcher = threading.Thread(target=poll)
    sandbox._ZYGOTE.stop()  # so that the sandbox's start-up is watched too, not only its workers
    watcher.start()
    try:
        xacro_loaded = dexmanip.load_hand(xacro_hand, cache=False)
        mjcf_loaded = dexmanip.load_hand(MODELS / "hands" / "wonik_allegro" / "right_hand.xml", cache=False)
        urdf_loaded = dexmanip.load_hand(urdf_hand, cache=False)
    finally:
        stop.set()
        watcher.join()
        remaining = signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert (xacro_loaded.model.nq, mjcf_loaded.model.nq, urdf_loaded.model.nq) == (9, 16, 1)
    assert len(timers) > 10
    assert states == {before}
    assert all(0 < t <= 600 for t in timers) and timers == sorted(timers, reverse=True)  # never re-armed
    assert 0 < remaining <= 600 and not fired  # the caller's alarm is still pending


# ---------------------------------------------------------------------------- confinement of xacro reads
@pytest.fixture
def model_dir(tmp_path, monkeypatch):
    """A model folder ``pkg/urdf`` (allowed: it and ``pkg``); the secrets lie outside, in ``tmp_path``."""
    (tmp_path / "secret.yaml").write_text(f"token: {SECRET}\n")
    (tmp_path / "secret.xacro").write_text(
        f'<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="{SECRET}"/></robot>'
    )
    (tmp_path / "pkg" / "urdf").mkdir(parents=True)
    os.symlink(tmp_path / "secret.yaml", tmp_path / "pkg" / "urdf" / "link.yaml")
    monkeypatch.setenv("DEXMANIP_TEST_SECRET", SECRET)
    return tmp_path / "pkg" / "urdf"


ESCAPES = {
    "alias": '<xacro:property name="ly" value="${{load_yaml}}"/><link name="x_${{ly(\'{secret}\')}}"/>',
    "alias_of_namespace": (
        '<xacro:property name="ns" value="${{xacro}}"/><link name="x_${{ns.load_yaml(\'{secret}\')}}"/>'
    ),
    "unicode_folding": "<link name=\"x_${{\uff4coad_yaml('{secret}')}}\"/>",
    "character_reference_env": '<link name="x_$&#40;env DEXMANIP_TEST_SECRET)"/>',
    "character_reference_call": "<link name=\"x_${{load_yaml&#40;'{secret}')}}\"/>",
    "namespace": "<link name=\"x_${{xacro.load_yaml('{secret}')}}\"/>",
    "symlink_in_the_folder": "<link name=\"x_${{xacro.load_yaml('link.yaml')}}\"/>",
    "import": "<link name=\"x_${{__import__('os').environ['DEXMANIP_TEST_SECRET']}}\"/>",
    "open": "<link name=\"x_${{open('{secret}').read()}}\"/>",
    "eval_open": '<link name="x_$(eval open)"/>',
    "eval_fullwidth_dunder": '<link name="x_$(eval [].\uff3f\uff3fclass\uff3f\uff3f)"/>',
    "frame_walk": '<link name="x_${{[g.gi_frame.f_globals for g in [(x for x in [1])]]}}"/>',
    "env": '<link name="x_$(env DEXMANIP_TEST_SECRET)"/>',
    "optenv": '<link name="x_$(optenv DEXMANIP_TEST_SECRET fallback)"/>',
    "find": '<link name="x_$(find somewhere_else)"/>',
    "cwd": '<link name="x_$(cwd)"/>',
    "include_absolute": '<xacro:include filename="{secret_xacro}"/>',
    "include_relative": '<xacro:include filename="../../secret.xacro"/>',
    "include_glob": '<xacro:include filename="{outside}/*.xacro"/>',
    "include_by_arg": '<xacro:arg name="f" default="{secret_xacro}"/><xacro:include filename="$(arg f)"/>',
    "include_computed": "<xacro:include filename=\"${{'{secret_xacro}'}}\"/>",
}


@pytest.mark.parametrize("case", sorted(ESCAPES))
def test_an_untrusted_xacro_reads_nothing_outside_its_folders(model_dir, case, capfd):
    outside = model_dir.parent.parent
    body = ESCAPES[case].format(secret=outside / "secret.yaml", secret_xacro=outside / "secret.xacro", outside=outside)
    path = model_dir / f"{case}.urdf.xacro"
    path.write_text(HEAD + body + JOINT)
    with pytest.raises(ModelLoadError) as info:
        dexmanip.load_hand(path, cache=False)
    message = str(info.value)
    captured = capfd.readouterr()
    assert "\n" not in message and message.startswith(str(path))
    assert SECRET not in message + captured.out + captured.err


def test_the_cli_refuses_an_alias_in_one_line_without_the_secret(model_dir):
    path = model_dir / "alias.urdf.xacro"
    path.write_text(HEAD + ESCAPES["alias"].format(secret=model_dir.parent.parent / "secret.yaml") + JOINT)
    proc = subprocess.run(
        [sys.executable, "-m", "dexmanip.cli", "info", str(path)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "--trust-model" in proc.stderr and "load_yaml" in proc.stderr
    assert SECRET not in proc.stdout + proc.stderr


def test_reads_inside_the_folders_work_and_trust_lifts_the_confinement(model_dir, tmp_path):
    (model_dir / "dims.yaml").write_text("width: 7\n")
    (model_dir / "part.xacro").write_text(
        '<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="from_include"/></robot>'
    )
    shared = tmp_path / "share" / "my_pkg"
    shared.mkdir(parents=True)
    body = (
        '<xacro:property name="d" value="${xacro.load_yaml(\'dims.yaml\')}"/><link name="w_${d.width}"/>'
        '<xacro:include filename="part.xacro"/><link name="p_$(find my_pkg)"/>'
    )
    path = model_dir / "ok.urdf.xacro"
    path.write_text(HEAD + body + JOINT)
    with pytest.raises(ModelLoadError, match=r"\$\(find 'my_pkg'\) names no folder"):
        dexmanip.load_hand(path, cache=False)
    # the links are not joined to the tree: the error lists them, showing what the expansion read
    with pytest.raises(ModelLoadError, match="exactly one root link") as info:
        dexmanip.load_hand(path, package_dirs=[tmp_path / "share"], cache=False)
    assert "'w_7'" in str(info.value) and "'from_include'" in str(info.value)
    assert f"'p_{shared.resolve()}'" in str(info.value)
    env = model_dir / "env.urdf.xacro"
    env.write_text(HEAD + '<link name="e_$(optenv DEXMANIP_TEST_SECRET none)"/>' + JOINT)
    with using_policy(ModelPolicy(trust_model=True)), pytest.raises(ModelLoadError) as trusted:
        dexmanip.load_hand(env, cache=False)
    assert f"'e_{SECRET}'" in str(trusted.value)  # trusted: the environment is the caller's


# ---------------------------------------------------------------------------- the hand cache
def test_hand_cache_is_bounded_least_recently_used_and_thread_safe():
    cache: HandCache[int] = HandCache(size=8)
    cache.put("a", 1)
    for i in range(7):
        cache.put(i, i)
    assert cache.get("a") == 1  # now the most recently used
    cache.put("b", 2)
    assert cache.get(0) is None and cache.get("a") == 1 and len(cache) == 8

    def hammer(k: int) -> None:
        for i in range(2000):
            cache.put((k, i % 50), i)
            cache.get((k, (i * 7) % 50))

    threads = [threading.Thread(target=hammer, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(cache) == 8
    cache.clear()
    assert len(cache) == 0
    with pytest.raises(ValueError, match="at least 1"):
        HandCache(size=0)


# ---------------------------------------------------------------------------- special and oversized mesh files
MJCF_WITH_MESH = """<mujoco><asset><mesh name="m" file="{mesh}"/></asset><worldbody><body name="palm">
<joint name="j" type="hinge" axis="0 0 1"/><geom type="mesh" mesh="m"/>
<body name="tip" pos="0.05 0 0"><geom type="sphere" size="0.01"/></body></body></worldbody></mujoco>"""
URDF_WITH_MESH = (
    HEAD.replace('<link name="base"/>', "")
    + ('<link name="base"><collision><geometry><mesh filename="{mesh}"/></geometry></collision></link>')
    + JOINT
)


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


def _sparse_stl(path: Path) -> Path:
    with open(path, "wb") as fh:
        fh.truncate(3 * 2**30)  # 3 GB, no blocks on disk
    return path


def _declares_4m_triangles(path: Path) -> Path:
    path.write_bytes(b"\0" * 80 + (4_000_000).to_bytes(4, "little"))
    return path


MESH_CASES = {
    "fifo": (_fifo, "is not a regular file (a FIFO, device or socket)"),
    "sparse_3gb": (_sparse_stl, "is 3,221,225,472 bytes, more than the mesh budget of 67,108,864 bytes"),
    "4m_triangles": (_declares_4m_triangles, "declares 4,000,000 triangles, more than the mesh budget of 1,000,000"),
}


@pytest.mark.parametrize("kind", ["mjcf", "urdf"])
@pytest.mark.parametrize("case", sorted(MESH_CASES))
def test_special_and_oversized_mesh_files_are_refused_before_they_are_read(tmp_path, kind, case):
    make, reason = MESH_CASES[case]
    mesh = make(tmp_path / "part.stl")
    model = tmp_path / ("hand.xml" if kind == "mjcf" else "hand.urdf")
    model.write_text((MJCF_WITH_MESH if kind == "mjcf" else URDF_WITH_MESH).format(mesh="part.stl"))
    start = time.monotonic()
    with pytest.raises(ModelLoadError) as info:
        dexmanip.load_hand(model, cache=False)
    message = str(info.value)
    assert time.monotonic() - start < 20  # not the 30 s time budget of a blocked compile, nor a hang
    assert "\n" not in message and reason in message and str(mesh) in message and str(model) in message


def test_mujoco_warnings_of_a_model_that_compiled_are_one_line_each(capsys):
    """MuJoCo's compile warnings come back from the child (the parent's stderr stays clean while it runs);
    for a model that compiled they are printed after it, one line each, naming the file."""
    from dexmanip.sandbox import print_mujoco_warnings

    print_mujoco_warnings(["Inertia matrix is too close to singular\nat DOF 8.", "second"], "hand.xml")
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "hand.xml: MuJoCo warning: Inertia matrix is too close to singular at DOF 8.",
        "hand.xml: MuJoCo warning: second",
    ]
