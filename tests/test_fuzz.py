"""Fuzzing the loaders: every kind of file dexmanip reads, mutated, gives a result or a DexmanipError.

Every input is a seed file with one to eight seeded mutations (byte flips, deletions, insertions of special
tokens, numbers replaced by ``nan`` / ``inf`` / ``1e308`` / 400-digit numbers, duplicated, swapped or
dropped lines, swapped XML attributes or YAML values, truncation). Input ``i`` of a run with seed ``s`` comes
from ``numpy.random.default_rng([s, i])`` alone, so any input can be regenerated on its own
(:func:`make_input`). The kind of an input is the prefix of its file name (:func:`kind_of`); the loaders
(:data:`LOADERS`) read the file and build what the command line would build before solving anything:

- ``grasp_*.yaml``: :func:`dexmanip.io.files.load_grasp`, then :func:`dexmanip.analyze` on success;
- ``comparison_*.yaml``: :func:`dexmanip.io.comparisons.load_comparison`, then every set built;
- ``sweep_*.yaml``, ``study_*.yaml``, ``optimization_*.yaml``, ``trajectory_*.yaml``: ``load_sweep``,
  ``load_study``, ``load_optimization``, ``load_trajectory`` (the problem is built, nothing is solved);
- ``mesh_*.stl``: a one-finger URDF and a one-finger MJCF whose collision geometry is that mesh, each
  through :func:`dexmanip.hand.load_hand` (written next to the mesh, :data:`MESH_URDF`, :data:`MESH_MJCF`);
- other ``.urdf``, ``.xml`` (MJCF), ``.urdf.xacro``: :func:`dexmanip.hand.load_hand` with ``cache=False``.

The seeds are the files under ``models/`` (grasps, comparisons, sweeps, studies, optimisations,
trajectories, the built-in hand as MJCF, xacro and URDF) and two STL meshes: a binary one of the Allegro
hand's and a small ASCII box. Inputs sit in ``work/in`` next to links to ``models/``'s folders, so that a
file's ``../grasps/...`` resolves as it does in ``models/``.

Each input must end in a result or a :class:`~dexmanip.errors.DexmanipError`, within :data:`SECONDS` of
wall-clock time and :data:`MEMORY_BYTES` of memory. Anything else (another exception, a timeout, a crash,
the memory budget exceeded) is an *escape*.

Runs
----
The default run (``DEXMANIP_FUZZ_N``, 1,000 inputs) loops in this process: a watchdog thread sends SIGUSR1
to the main thread after :data:`SECONDS`, and the growth of the peak resident memory is checked
after each input. ``DEXMANIP_FUZZ_FORK=1`` runs each input in a forked child instead, with
``RLIMIT_AS`` set in the child only and the wall-clock limit enforced by the parent: a segfault, a hang
inside native code or an allocation beyond the budget then shows as an escape instead of ending the
run. ``DEXMANIP_FUZZ_SEED`` changes the seed; ``DEXMANIP_FUZZ_REPORT=path.json`` writes every outcome.

Known escapes
-------------
:data:`KNOWN_ESCAPES` lists the escapes found so far, by signature (exception type and the function that
raised it); a minimal reproducer of each is saved under ``tests/data/fuzz_regressions/``. The main test
stays strict: it fails on any escape whose signature is not listed, so a new bug is never hidden by an
old one; the known ones are counted and printed. :func:`test_fuzz_regression` runs each saved reproducer
as an ``xfail(strict=False)`` test, which starts to XPASS when the loader is fixed; a fixed reproducer then
moves to :data:`FIXED` and stays, a strict test that the fix holds. A reproducer's name says its kind
(``sweep_*.yaml``, ``mesh_*.stl``, ...) as an input's does.

One-line errors
---------------
:data:`CLI_HOSTILE` runs ``dexmanip`` on hostile files (``tests/data/fuzz_regressions/cli/`` and the
reproducers): each error must be exactly one stderr line with exit code 2, nothing a native library or
Python's warnings printed ahead of it, and no file left in the current folder.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import resource
import select
import shutil
import signal
import sys
import threading
import time
import traceback
import warnings
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pytest

import dexmanip
from dexmanip.errors import DexmanipError
from dexmanip.hand import load_hand
from dexmanip.io.comparisons import load_comparison
from dexmanip.io.files import load_grasp
from dexmanip.io.optimizations import load_optimization
from dexmanip.io.studies import load_study
from dexmanip.io.sweeps import load_sweep
from dexmanip.io.trajectories import load_trajectory

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
REGRESSIONS = Path(__file__).resolve().parent / "data" / "fuzz_regressions"

N = int(os.environ.get("DEXMANIP_FUZZ_N", "1000"))
SEED = int(os.environ.get("DEXMANIP_FUZZ_SEED", "12"))
FORK = os.environ.get("DEXMANIP_FUZZ_FORK", "") == "1"
REPORT = os.environ.get("DEXMANIP_FUZZ_REPORT", "")
#: Wall-clock budget of one input [s].
SECONDS = 10.0
#: Memory budget of one input [bytes]: growth of the peak RSS in-process, address space in a child.
MEMORY_BYTES = 2 << 30

#: Escapes found so far: signature -> reproducer under tests/data/fuzz_regressions/ (see module doc).
KNOWN_ESCAPES: dict[str, str] = {}
#: Escapes found by this fuzzer and fixed since: their reproducers must now give a DexmanipError or a result.
FIXED = {
    "urdf_limit_vector.urdf",  # a joint limit of several numbers: now a one-line ModelLoadError
    "grasp_ik_offset_10m.yaml",  # a singular IK step (a contact 10 m off its link): now no step, unreachable
    "grasp_hand_name_too_long.yaml",  # ENAMETOOLONG from Path.is_file(): now a ModelLoadError
    # a 10 GB string in a xacro expression: the child that expands it caps its own address space (2 GiB,
    # RLIMIT_AS) and the loader says so in one line
    "xacro_string_bomb.urdf.xacro",
    # a nan vertex in a fingertip's collision mesh (URDF): IndexError in the pad search; now the mesh check
    # before any parser reads it refuses the file (ModelFileError), and the pad search refuses such vertices
    "mesh_nan_vertex.stl",
    # a file name over NAME_MAX in a base / set / sweep field: OSError from Path.is_file(); now GraspSpecErrors
    "sweep_base_name_too_long.yaml",
    "comparison_set_name_too_long.yaml",
    "study_sweep_name_too_long.yaml",
    "study_grid_num_huge.yaml",  # a grid of 10**400 points: ValueError from numpy; now checked against --max-designs
}

# ---------------------------------------------------------------------------- mutations
TOKENS: tuple[bytes, ...] = (
    b"nan",
    b"NaN",
    b"inf",
    b"-inf",
    b".inf",
    b"1e308",
    b"-1e308",
    b"1e999",
    b"1e-320",
    b"-",
    b"<",
    b">",
    b"&",
    b"]]>",
    b"*a",
    b"&a",
    b": ",
    b"\t",
    b"\x00",
    b"\xff",
    b"\xef\xbb\xbf",
    b"\r",
    b'"',
    b"'",
    b"{",
    b"}",
    b"[",
    b"]",
    b"${",
    b"$(",
    b"9" * 400,
    b"1" * 5000,
    b"0." + b"0" * 400 + b"1",
    b"0x10",
    b"---",
    b"? ",
    b"!!binary",
    b"!!python/object:os.system",
    b"<<: *a",
    b"&amp;",
    b"&#0;",
    b"&#xD800;",
    b"<!ENTITY a 'b'>",
    b"<![CDATA[",
    b"<!--",
    b"-->",
    b"\\",
    b"%",
    b"~",
    b"null",
    b"yes",
    b"$(arg l1)",
    b"$(env HOME)",
    b"$(find dexmanip)",
    b"${l1*l2}",
    b"${load_yaml('x.yaml')}",
    b'<xacro:include filename="x.xacro"/>',
    b'<xacro:property name="l1" value="0"/>',
    b"<include file='x.xml'/>",
)
NUMBER_TOKENS: tuple[bytes, ...] = (
    b"nan",
    b"inf",
    b"-inf",
    b"1e308",
    b"-1e308",
    b"1e999",
    b"1e-320",
    b"0",
    b"-0",
    b"",
    b"-",
    b"1e",
    b".",
    b"1_0",
    b"0x1p3",
    b"9" * 400,
    b"1" * 5000,
    b"1 2",
    b"1,2",
)
_NUMBER = re.compile(rb"-?\d+\.?\d*(?:[eE][-+]?\d+)?")
_XML_ATTR = re.compile(rb'([A-Za-z_][\w:.-]*)="([^"]*)"')
_YAML_VALUE = re.compile(rb"(?m)(:\s+)([^\s#{\[][^\n#,}\]]*)")


def _position(rng: np.random.Generator, data: bytes) -> int:
    return int(rng.integers(0, len(data) + 1))


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def m_flip(rng: np.random.Generator, data: bytes) -> bytes:
    """One byte replaced by a random byte, or one bit flipped."""
    if not data:
        return data
    i = int(rng.integers(0, len(data)))
    new = int(rng.integers(0, 256)) if rng.random() < 0.5 else data[i] ^ (1 << int(rng.integers(0, 8)))
    return data[:i] + bytes([new]) + data[i + 1 :]


def m_delete(rng: np.random.Generator, data: bytes) -> bytes:
    """A span of 1 to 64 bytes deleted."""
    i = _position(rng, data)
    return data[:i] + data[i + int(rng.integers(1, 65)) :]


def m_insert(rng: np.random.Generator, data: bytes) -> bytes:
    """A special token inserted anywhere."""
    i = _position(rng, data)
    return data[:i] + TOKENS[int(rng.integers(0, len(TOKENS)))] + data[i:]


def m_number(rng: np.random.Generator, data: bytes) -> bytes:
    """A number replaced by nan, inf, 1e308, a 400-digit number, an empty string, ..."""
    spans = [m.span() for m in _NUMBER.finditer(data)]
    if not spans:
        return m_insert(rng, data)
    a, b = spans[int(rng.integers(0, len(spans)))]
    return data[:a] + NUMBER_TOKENS[int(rng.integers(0, len(NUMBER_TOKENS)))] + data[b:]


def m_duplicate_line(rng: np.random.Generator, data: bytes) -> bytes:
    """A line repeated (duplicate keys, elements, joints)."""
    lines = _lines(data)
    i = int(rng.integers(0, len(lines)))
    return b"\n".join([*lines[: i + 1], lines[i], *lines[i + 1 :]])


def m_drop_line(rng: np.random.Generator, data: bytes) -> bytes:
    """A line removed."""
    lines = _lines(data)
    i = int(rng.integers(0, len(lines)))
    return b"\n".join(lines[:i] + lines[i + 1 :])


def m_swap_lines(rng: np.random.Generator, data: bytes) -> bytes:
    """Two lines swapped."""
    lines = _lines(data)
    i, j = (int(x) for x in rng.integers(0, len(lines), size=2))
    lines[i], lines[j] = lines[j], lines[i]
    return b"\n".join(lines)


def m_swap_values(rng: np.random.Generator, data: bytes) -> bytes:
    """Two XML attribute values (or two YAML values) swapped, or two attribute names."""
    pattern = _XML_ATTR if data.lstrip().startswith(b"<") else _YAML_VALUE
    found = list(pattern.finditer(data))
    if len(found) < 2:
        return m_swap_lines(rng, data)
    i, j = sorted(int(x) for x in rng.choice(len(found), size=2, replace=False))
    group = 1 if pattern is _XML_ATTR and rng.random() < 0.3 else 2
    a, b = found[i], found[j]
    return (
        data[: a.start(group)]
        + b.group(group)
        + data[a.end(group) : b.start(group)]
        + a.group(group)
        + data[b.end(group) :]
    )


def m_truncate(rng: np.random.Generator, data: bytes) -> bytes:
    """The file cut short."""
    return data[: _position(rng, data)]


MUTATIONS: tuple[tuple[Callable[[np.random.Generator, bytes], bytes], float], ...] = (
    (m_flip, 1.0),
    (m_delete, 1.0),
    (m_insert, 2.0),
    (m_number, 3.0),
    (m_duplicate_line, 1.5),
    (m_drop_line, 1.0),
    (m_swap_lines, 0.5),
    (m_swap_values, 1.5),
    (m_truncate, 0.3),
)
_WEIGHTS = np.array([w for _, w in MUTATIONS]) / sum(w for _, w in MUTATIONS)


def mutate(rng: np.random.Generator, data: bytes) -> tuple[bytes, list[str]]:
    """One to eight mutations of ``data`` (geometric count), and their names."""
    names = []
    for _ in range(min(8, int(rng.geometric(0.5)))):
        fn = MUTATIONS[int(rng.choice(len(MUTATIONS), p=_WEIGHTS))][0]
        data = fn(rng, data)
        names.append(fn.__name__[2:])
    return data, names


# ---------------------------------------------------------------------------- seeds and loaders
#: The folders of ``models/`` whose YAML files are seeds, and the kind (file-name prefix) of their inputs.
YAML_KINDS = {
    "grasps": "grasp",
    "comparisons": "comparison",
    "sweeps": "sweep",
    "studies": "study",
    "optimizations": "optimization",
    "trajectories": "trajectory",
}


@dataclass(frozen=True)
class Seed:
    """A seed file: its name in the fuzz folder (its prefix or suffix picks the loader) and its bytes."""

    name: str
    data: bytes

    @property
    def kind(self) -> str:
        return kind_of(Path(self.name))


def kind_of(path: Path) -> str:
    """The loader of a file: ``grasp``, ``comparison``, ..., ``mesh`` by its name's prefix, else ``hand``."""
    prefix = path.name.split("_", 1)[0]
    if path.suffix == ".yaml":
        return prefix if prefix in YAML_KINDS.values() else "grasp"
    if path.suffix.lower() == ".stl":
        return "mesh"
    return "hand"


def _urdf_from_xacro() -> bytes:
    import xacro

    return xacro.process_file(str(MODELS / "three_finger_hand.urdf.xacro")).toxml().encode("utf-8")


def _ascii_box_stl() -> bytes:
    """An ASCII STL of a 10 mm box centred on the origin (12 triangles)."""
    corners = np.array([[x, y, z] for x in (-0.005, 0.005) for y in (-0.005, 0.005) for z in (-0.005, 0.005)])
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1)]
    faces += [(2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    lines = ["solid box"]
    for face in faces:
        a, b, c = corners[list(face)]
        n = np.cross(b - a, c - a)
        lines += [f"  facet normal {n[0]:g} {n[1]:g} {n[2]:g}", "    outer loop"]
        lines += [f"      vertex {v[0]:g} {v[1]:g} {v[2]:g}" for v in (a, b, c)]
        lines += ["    endloop", "  endfacet"]
    return "\n".join([*lines, "endsolid box", ""]).encode()


def seeds() -> list[Seed]:
    """The shipped files of every kind, the MJCF and xacro hands, a URDF made from the xacro, two meshes."""
    out = []
    for folder, kind in YAML_KINDS.items():
        out += [Seed(f"{kind}_{p.name}", p.read_bytes()) for p in sorted((MODELS / folder).glob("*.yaml"))]
    out.append(Seed("three_finger_hand.xml", (MODELS / "three_finger_hand.xml").read_bytes()))
    out.append(Seed("three_finger_hand.urdf.xacro", (MODELS / "three_finger_hand.urdf.xacro").read_bytes()))
    out.append(Seed("three_finger_hand.urdf", _urdf_from_xacro()))
    out.append(
        Seed("mesh_link_13.0.stl", (MODELS / "hands" / "wonik_allegro" / "assets" / "link_13.0.stl").read_bytes())
    )
    out.append(Seed("mesh_box_ascii.stl", _ascii_box_stl()))
    return out


def make_input(seed_value: int, i: int, all_seeds: list[Seed]) -> tuple[Seed, bytes, list[str]]:
    """Input ``i`` of the run with seed ``seed_value``: its seed file, its bytes, the mutations applied."""
    rng = np.random.default_rng([seed_value, i])
    base = all_seeds[i % len(all_seeds)]
    data, names = mutate(rng, base.data)
    return base, data, names


#: The one-finger hands a mutated mesh is loaded with (``{mesh}``: the mesh's file name, same folder).
MESH_URDF = """<?xml version="1.0"?>
<robot name="mesh_finger">
  <link name="palm"/>
  <joint name="j1" type="revolute">
    <parent link="palm"/><child link="l1"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <link name="l1">
    <collision><origin xyz="0 0 0.01"/><geometry><mesh filename="{mesh}" scale="1 1 1"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="f1_tip"/><origin xyz="0 0 0.03" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <link name="f1_tip"><collision><geometry><mesh filename="{mesh}"/></geometry></collision></link>
</robot>
"""
MESH_MJCF = """<mujoco model="mesh_finger">
  <compiler angle="radian"/>
  <asset><mesh name="m" file="{mesh}"/></asset>
  <worldbody>
    <body name="palm">
      <body name="l1">
        <joint name="j1" type="hinge" axis="0 1 0" range="-1.5 1.5"/>
        <geom type="mesh" mesh="m" pos="0 0 0.01"/>
        <body name="f1_tip" pos="0 0 0.03">
          <joint name="j2" type="hinge" axis="0 1 0" range="-1.5 1.5"/>
          <geom type="mesh" mesh="m"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _load_mesh(path: Path) -> object:
    """The mesh as the collision geometry of a one-finger URDF, then (binary STL: MuJoCo reads no ASCII STL)
    of a one-finger MJCF."""
    out = []
    hands = ((".urdf", MESH_URDF), (".xml", MESH_MJCF))
    for suffix, text in hands[: 1 if path.read_bytes()[:6] == b"solid " else 2]:
        hand = path.with_name(f"{path.stem}_hand{suffix}")
        hand.write_text(text.format(mesh=path.name))
        out.append(load_hand(hand, cache=False))
    return out


def _load_comparison(path: Path) -> object:
    return load_comparison(path).build()


#: What the fuzz test runs on a file of each kind (see the module docstring).
LOADERS: dict[str, Callable[[Path], object]] = {
    "grasp": lambda path: dexmanip.analyze(load_grasp(path)),
    "comparison": _load_comparison,
    "sweep": load_sweep,
    "study": load_study,
    "optimization": load_optimization,
    "trajectory": load_trajectory,
    "mesh": _load_mesh,
    "hand": lambda path: load_hand(path, cache=False),
}


def load(path: Path) -> object:
    """What the fuzz test runs on one file: the loader of its kind (:func:`kind_of`)."""
    return LOADERS[kind_of(path)](path)


# ---------------------------------------------------------------------------- running one input
@dataclass
class Outcome:
    """How one input ended: ``ok``, ``error`` (a DexmanipError) or an escape (``exception``, ``timeout``,
    ``memory``, ``crash``), with the exception type, the signature and the traceback's last line."""

    kind: str
    type: str = ""
    signature: str = ""
    last_line: str = ""
    seconds: float = 0.0

    @property
    def escaped(self) -> bool:
        return self.kind not in ("ok", "error")


class InputTimeout(BaseException):
    """Raised in the main thread when an input exceeds :data:`SECONDS` (a BaseException: loaders that
    catch ``Exception`` do not swallow it)."""


_PACKAGE = Path(dexmanip.__file__).resolve().parent


def signature(exc: BaseException) -> str:
    """``Type@file:function`` of the innermost dexmanip frame in ``exc``'s traceback (else the innermost).

    dexmanip's frame, not numpy's or Pinocchio's, tells two bugs apart: a ``LinAlgError`` from the IK and
    one from the force ellipsoid both end in ``numpy.linalg``.
    """
    frames = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in frames if Path(f.filename).resolve().is_relative_to(_PACKAGE)]
    frame = (ours or frames or [None])[-1]
    where = f"{Path(frame.filename).name}:{frame.name}" if frame is not None else "?"
    return f"{type(exc).__name__}@{where}"


def _last_line(exc: BaseException) -> str:
    return traceback.format_exception_only(type(exc), exc)[-1].strip()[:300]


#: After SIGUSR1, how long the main thread may stay unresponsive (stuck in native code) before the run is
#: ended with a traceback of every thread [s]: a hang fails loudly instead of stalling the suite.
GRACE_SECONDS = 20.0


class _Watchdog:
    """Sends SIGUSR1 to the main thread once the armed deadline passes (one thread for the whole run).

    If the main thread does not disarm it within :data:`GRACE_SECONDS` after that (a hang inside native
    code, where no Python signal handler can run), the watchdog prints every thread's traceback and the
    input (``current``) to stderr and ends the process with exit code 70.
    """

    def __init__(self) -> None:
        self.deadline: float | None = None
        self.current = ""
        self.stopped = False
        self.main = threading.main_thread().ident
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        fired: float | None = None
        while not self.stopped:
            time.sleep(0.05)
            deadline = self.deadline
            if deadline is None:
                fired = None
            elif fired is None and time.monotonic() > deadline:
                fired = time.monotonic()
                assert self.main is not None
                signal.pthread_kill(self.main, signal.SIGUSR1)
            elif fired is not None and time.monotonic() > fired + GRACE_SECONDS:
                import faulthandler

                sys.stderr.write(f"\nfuzz: input {self.current} hangs in native code; ending the run\n")
                faulthandler.dump_traceback(all_threads=True)
                os._exit(70)


@contextlib.contextmanager
def watchdog() -> Iterator[_Watchdog]:
    def expired(signum: int, frame: object) -> None:
        raise InputTimeout

    previous = signal.signal(signal.SIGUSR1, expired)
    dog = _Watchdog()
    dog.thread.start()
    try:
        yield dog
    finally:
        dog.stopped = True
        dog.deadline = None
        dog.thread.join()
        signal.signal(signal.SIGUSR1, previous)


def _memory_error_in(exc: BaseException) -> BaseException | None:
    """The MemoryError among ``exc``'s causes and contexts, if any."""
    seen: set[int] = set()
    todo: list[BaseException | None] = [exc]
    while todo:
        e = todo.pop()
        if e is None or id(e) in seen:
            continue
        seen.add(id(e))
        if isinstance(e, MemoryError):
            return e
        todo += [e.__cause__, e.__context__]
    return None


def _peak_rss() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def run_inline(path: Path, dog: _Watchdog | None) -> Outcome:
    """Run the loader on ``path`` in this process, with the watchdog armed (if given)."""
    start, rss = time.monotonic(), _peak_rss()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                if dog is not None:
                    dog.current = str(path)
                    dog.deadline = start + SECONDS
                load(path)
            finally:
                if dog is not None:
                    dog.deadline = None
        outcome = Outcome("ok")
    except DexmanipError as exc:
        cause = _memory_error_in(exc)
        if cause is None or "of memory (the budget)" in str(exc):  # none, or the loader's own memory budget
            outcome = Outcome("error")
        else:  # the budget was hit (RLIMIT_AS in a child), however the loader reported it
            outcome = Outcome("memory", "MemoryError", f"memory@{signature(cause).split('@', 1)[1]}", _last_line(exc))
    except InputTimeout as exc:
        outcome = Outcome("timeout", "InputTimeout", "timeout", f"more than {SECONDS:g} s", 0.0)
        outcome.signature = f"timeout@{signature(exc).split('@', 1)[1]}"
    except Exception as exc:  # the thing under test: anything that is not a DexmanipError escapes
        outcome = Outcome("exception", type(exc).__name__, signature(exc), _last_line(exc))
    outcome.seconds = time.monotonic() - start
    grown = _peak_rss() - rss
    if outcome.kind in ("ok", "error") and outcome.seconds > SECONDS:
        outcome = Outcome("timeout", "", "timeout@uninterruptible", f"took {outcome.seconds:.1f} s", outcome.seconds)
    if outcome.kind in ("ok", "error") and grown > MEMORY_BYTES:
        outcome = Outcome("memory", "", "memory", f"peak memory grew by {grown / 2**20:.0f} MiB", outcome.seconds)
    return outcome


def _address_space() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[0]) * resource.getpagesize()


def run_forked(path: Path) -> Outcome:
    """Run the loader on ``path`` in a forked child limited to :data:`MEMORY_BYTES` more address space."""
    r, w = os.pipe()
    start = time.monotonic()
    pid = os.fork()
    if pid == 0:  # child: never returns
        os.close(r)
        try:
            limit = _address_space() + MEMORY_BYTES
            resource.setrlimit(resource.RLIMIT_AS, (limit, resource.getrlimit(resource.RLIMIT_AS)[1]))
            outcome = run_inline(path, None)
            if outcome.type == "MemoryError" and outcome.kind == "exception":
                outcome.kind, outcome.signature = "memory", f"memory@{outcome.signature.split('@', 1)[1]}"
            data = json.dumps(asdict(outcome)).encode()
        except BaseException as exc:
            data = json.dumps(asdict(Outcome("crash", type(exc).__name__, "crash@child", _last_line(exc)))).encode()
        os.write(w, data[:60000])
        os._exit(0)
    os.close(w)
    try:
        ready, _, _ = select.select([r], [], [], SECONDS)
        if not ready:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return Outcome("timeout", "", "timeout@child", f"more than {SECONDS:g} s", time.monotonic() - start)
        chunks = []
        while chunk := os.read(r, 65536):
            chunks.append(chunk)
        _, status = os.waitpid(pid, 0)
    finally:
        os.close(r)
    if os.WIFSIGNALED(status) or not chunks:
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else 0
        name = signal.Signals(sig).name if sig else f"exit {os.WEXITSTATUS(status)}"
        return Outcome("crash", name, f"crash@{name}", f"child died: {name}", time.monotonic() - start)
    return Outcome(**json.loads(b"".join(chunks)))


# ---------------------------------------------------------------------------- the campaign
@dataclass
class Record:
    """One input of a run and how it ended."""

    index: int
    seed_file: str
    mutations: list[str]
    outcome: Outcome
    saved: str = ""


def workspace(folder: Path) -> Path:
    """The folder inputs are written to (not created): ``in`` inside ``folder``'s ``work`` folder, next to
    links to ``models/``'s folders (``hands``, ``grasps``, ... in ``work``), so that ``../grasps/...`` resolves."""
    (folder / "work").mkdir(parents=True, exist_ok=True)
    for name in ("hands", *YAML_KINDS):
        with contextlib.suppress(FileExistsError):
            (folder / "work" / name).symlink_to(MODELS / name, target_is_directory=True)
    return folder / "work" / "in"


def run_campaign(n: int, seed_value: int, folder: Path, *, fork: bool = FORK) -> list[Record]:
    """Run inputs 0..n-1; the files of escaping inputs are kept in ``folder/escapes``."""
    all_seeds = seeds()
    work = workspace(folder)
    escapes = folder / "escapes"
    escapes.mkdir(parents=True, exist_ok=True)
    records = []
    with contextlib.ExitStack() as stack:
        dog = None if fork else stack.enter_context(watchdog())
        for i in range(n):
            base, data, names = make_input(seed_value, i, all_seeds)
            shutil.rmtree(work, ignore_errors=True)
            work.mkdir()
            path = work / base.name
            path.write_bytes(data)
            outcome = run_forked(path) if fork else run_inline(path, dog)
            rec = Record(i, base.name, names, outcome)
            if outcome.escaped:
                kept = escapes / f"{i:05d}_{base.name}"
                kept.write_bytes(data)
                rec.saved = str(kept)
            records.append(rec)
            if (i + 1) % 1000 == 0:  # seen with pytest -s: a long run shows how far it got
                print(f"fuzz: {i + 1} of {n} inputs, {sum(r.outcome.escaped for r in records)} escapes", flush=True)
    return records


def summary(records: list[Record], seed_value: int) -> str:
    counts = Counter(r.outcome.kind for r in records)
    by_seed = Counter((r.seed_file, r.outcome.kind) for r in records)
    lines = [f"fuzz: {len(records)} inputs, seed {seed_value}: " + ", ".join(f"{k} {v}" for k, v in counts.items())]
    for name in sorted({r.seed_file for r in records}):
        parts = ", ".join(f"{k} {v}" for (s, k), v in sorted(by_seed.items()) if s == name)
        lines.append(f"  {name}: {parts}")
    for r in records:
        if r.outcome.escaped:
            known = " (known)" if r.outcome.signature in KNOWN_ESCAPES else ""
            lines.append(
                f"  ESCAPE{known} #{r.index} {r.seed_file} [{'+'.join(r.mutations)}] "
                f"{r.outcome.signature}: {r.outcome.last_line} -> {r.saved}"
            )
    return "\n".join(lines)


def test_fuzz_loaders(tmp_path):
    start = time.monotonic()
    records = run_campaign(N, SEED, tmp_path)
    text = summary(records, SEED) + f"\n  ({time.monotonic() - start:.1f} s)"
    print(text)
    if REPORT:
        Path(REPORT).write_text(
            json.dumps({"seed": SEED, "n": N, "fork": FORK, "records": [asdict(r) for r in records]}, indent=1)
        )
    counts = Counter(r.outcome.kind for r in records)
    assert len(records) == N
    # the mutations reach both ends: some inputs still load, most are refused with a DexmanipError
    assert counts["ok"] > 0.02 * N and counts["error"] > 0.3 * N, text
    new = [r for r in records if r.outcome.escaped and r.outcome.signature not in KNOWN_ESCAPES]
    assert not new, "new escapes (save a reproducer under tests/data/fuzz_regressions/):\n" + text


# ---------------------------------------------------------------------------- mutations and regressions
def test_inputs_are_reproducible_and_mutated():
    all_seeds = seeds()
    a = [make_input(SEED, i, all_seeds)[1] for i in range(50)]
    b = [make_input(SEED, i, all_seeds)[1] for i in range(50)]
    assert a == b
    assert all(data != all_seeds[i % len(all_seeds)].data for i, data in enumerate(a[:20]) if data)
    assert len({make_input(SEED + 1, i, all_seeds)[1] for i in range(50)} ^ set(a)) > 50


def test_every_mutation_changes_its_input():
    rng = np.random.default_rng(0)
    data = (MODELS / "three_finger_hand.xml").read_bytes()
    for fn, _ in MUTATIONS:
        assert any(fn(rng, data) != data for _ in range(5)), fn.__name__


def test_watchdog_interrupts_a_slow_input():
    before = signal.getsignal(signal.SIGUSR1)
    start = time.monotonic()
    with watchdog() as dog:
        dog.deadline = time.monotonic() + 0.2
        with pytest.raises(InputTimeout):
            time.sleep(5)
        dog.deadline = None
    assert time.monotonic() - start < 2.0
    assert signal.getsignal(signal.SIGUSR1) is before


def test_watchdog_ends_a_run_stuck_in_native_code():
    """SIGUSR1 blocked stands for native code that never returns to the interpreter: exit 70, tracebacks."""
    import subprocess

    code = (
        "import signal, sys, time; sys.path.insert(0, sys.argv[1]); import test_fuzz as t\n"
        "t.GRACE_SECONDS = 0.5\n"
        "signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGUSR1})\n"
        "with t.watchdog() as dog:\n"
        "    dog.current = 'stuck.urdf'; dog.deadline = time.monotonic() + 0.2\n"
        "    time.sleep(30)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(Path(__file__).parent)], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 70
    assert "input stuck.urdf hangs in native code" in out.stderr
    assert "most recent call first" in out.stderr  # faulthandler's dump of the stuck thread


def _regressions() -> list[Path]:
    if not REGRESSIONS.is_dir():
        return []
    suffixes = {".yaml", ".urdf", ".xml", ".xacro", ".stl"}
    return sorted(p for p in REGRESSIONS.iterdir() if p.is_file() and p.suffix in suffixes)


@pytest.mark.parametrize(
    "path",
    [
        p if p.name in FIXED else pytest.param(p, marks=pytest.mark.xfail(strict=False, reason="a known escape"))
        for p in _regressions()
    ],
    ids=lambda p: p.name,
)
def test_fuzz_regression(path: Path, tmp_path: Path) -> None:
    work = workspace(tmp_path)
    work.mkdir()
    target = work / path.name  # the loader picks by the name's prefix and suffix (kind_of)
    shutil.copyfile(path, target)
    outcome = run_forked(target)  # in a child: a reproducer may hang, crash or exhaust memory
    assert not outcome.escaped, f"{outcome.signature}: {outcome.last_line}"


def test_known_escapes_have_reproducers():
    files = {p.name for p in _regressions()}
    assert set(KNOWN_ESCAPES.values()) <= files
    assert all(sig.count("@") == 1 for sig in KNOWN_ESCAPES)


# ---------------------------------------------------------------------------- the command line's one line
#: Hostile files (in ``tests/data/fuzz_regressions/`` and its ``cli/``) and the command run on each: stderr
#: must be the one-line error, exit code 2. Before, MuJoCo's compile warning (and a MUJOCO_LOG.TXT in the
#: current folder) or coal's "eigen: too many iterations" lines (a nan glued into an STL number) came ahead
#: of the error.
CLI_HOSTILE = {
    "mjcf_body_pos_1e30.xml": ["info"],
    "mesh_glued_nan_hand.urdf": ["info"],
    "mesh_nan_obj_hand.urdf": ["info"],
    "mesh_nan_dae_hand.urdf": ["info"],
    "grasp_hand_name_too_long_cli.yaml": ["analyze"],
    "sweep_base_name_too_long.yaml": ["sweep", "-o", "out"],
    "study_sweep_name_too_long.yaml": ["study", "-o", "out"],
    "comparison_set_name_too_long.yaml": ["compare"],
}


@pytest.mark.parametrize("name", sorted(CLI_HOSTILE))
def test_cli_error_on_a_hostile_file_is_one_line(name: str, tmp_path: Path) -> None:
    import subprocess

    work = workspace(tmp_path)
    work.mkdir()
    for path in [*_regressions(), *(REGRESSIONS / "cli").iterdir()]:  # the fuzz reproducers, and these
        shutil.copyfile(path, work / path.name)
    command = CLI_HOSTILE[name]
    env = {**os.environ, "PYTHONPATH": str(_PACKAGE.parent)}
    out = subprocess.run(
        [sys.executable, "-m", "dexmanip.cli", command[0], name, *command[1:]],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    lines = out.stderr.splitlines()
    assert out.returncode == 2, out.stderr
    assert len(lines) == 1 and lines[0].startswith("dexmanip: error: "), out.stderr
    assert name in lines[0] or name.removesuffix("_hand.urdf") in lines[0]  # the message names the culprit
    assert not (work / "MUJOCO_LOG.TXT").exists()  # nothing written into the user's folder


@pytest.mark.parametrize("fails", [True, False])
def test_cli_holds_numpy_warnings_behind_a_user_error(fails: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """numpy's overflow warning before a user error: only the error's line; before a result: the warning."""
    from click.testing import CliRunner

    import dexmanip.io.files
    from dexmanip.cli import cli
    from dexmanip.errors import GraspSpecError

    real = dexmanip.io.files.load_grasp
    path = str(MODELS / "grasps" / "paper_s1.yaml")
    error = GraspSpecError(path, "object.radius", "must be a finite number in [1e-6, 1000] m, got 1e308")

    def overflowing(path: str, **kw: object) -> object:
        assert np.isinf(np.float64(1e308) * 10.0)  # RuntimeWarning: overflow encountered in scalar multiply
        if fails:
            raise error
        return real(path, **kw)

    monkeypatch.setattr(dexmanip.io.files, "load_grasp", overflowing)
    with warnings.catch_warnings(record=True) as seen:  # what the command lets through to Python's warnings
        warnings.simplefilter("always")
        out = CliRunner().invoke(cli, ["analyze", path])
    overflows = [w for w in seen if issubclass(w.category, RuntimeWarning) and "overflow" in str(w.message)]
    if fails:
        assert out.exit_code == 2
        assert out.stderr.splitlines() == [f"dexmanip: error: {error}"]
        assert overflows == []  # held, then dropped: the error is the only line
    else:
        assert out.exit_code == 0, out.stderr
        assert len(overflows) == 1  # held until the command ended, then shown
        assert "M_v" in out.stdout


@pytest.mark.parametrize(
    ("text", "finite"),
    [
        (b"v 0 0 0\nv 3.3e38 0 0\n", True),  # within float32 (max ~3.40e38)
        (b"v 0 0 0\nv 3.5e38 0 0\n", False),  # beyond: the parsers read inf
        (b"v 1" + b"0" * 39 + b" 0 0\n", False),  # 1e39 written out in digits
        (b"v " + b"9" * 38 + b" 0 0\n", True),  # 1e38 - 1: within
        (b"v 0.5 -0.0nan05 1\n", False),  # glued together, as assimp reads it
        (b"vt 0.5 INF\n", False),
        (b"# a nan in a comment\nv 0 0 0\n", True),  # only coordinates count
    ],
)
def test_obj_coordinates_are_checked_as_float32(text: bytes, finite: bool, tmp_path: Path) -> None:
    from dexmanip.errors import ModelFileError
    from dexmanip.hand.policy import check_asset_file

    path = tmp_path / "m.obj"
    path.write_bytes(text)
    if finite:
        check_asset_file(path, "hand.urdf")
    else:
        with pytest.raises(ModelFileError, match="not a finite number"):
            check_asset_file(path, "hand.urdf")
