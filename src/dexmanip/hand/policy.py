"""What a model file may do while it loads: the files it may read and the budgets it must keep.

An untrusted model (the default) may read files only inside its own folder, that folder's parent (the
usual ``urdf/`` + ``meshes/`` layout of a ROS package) and the declared package folders; xacro may not read
the environment or YAML files. ``--trust-model`` lifts that. The budgets (joints, xacro time) are stated
defaults the command line can raise; a model file cannot raise its own.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
from collections.abc import Iterator, Sequence
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ModelFileError, ModelLoadError


@dataclass(frozen=True)
class ModelPolicy:
    """What a model file may do while it loads: the reads it may make and the budgets it must keep.

    Attributes
    ----------
    trust_model
        Let the model read files outside its own folder (and its parent, the usual ``urdf/`` + ``meshes/``
        package layout) and the declared package folders, and let xacro read the environment and YAML
        files (``$(env ...)``, ``load_yaml``). Off by default: an untrusted file cannot read, say, a
        private key into a mesh that ends up in a shared HTML export.
    max_joints
        Most joints a hand may have (a 2,000-joint file would need gigabytes of Pinocchio data).
    xacro_seconds
        Longest a model expansion may take in its child process [s] (a xacro expansion, the URDF check by
        Pinocchio's parser, an MJCF compile; see :mod:`dexmanip.sandbox`).
    """

    trust_model: bool = False
    max_joints: int = 200
    xacro_seconds: float = 30.0


_DEFAULT_POLICY = ModelPolicy()
_POLICY: ContextVar[ModelPolicy | None] = ContextVar("dexmanip_model_policy", default=None)


def model_policy() -> ModelPolicy:
    """The :class:`ModelPolicy` in force (set by :func:`using_policy`, e.g. from the command line)."""
    return _POLICY.get() or _DEFAULT_POLICY


@contextlib.contextmanager
def using_policy(policy: ModelPolicy) -> Iterator[ModelPolicy]:
    """Load models under ``policy`` inside the block (the command line's ``--trust-model``, budgets)."""
    token = _POLICY.set(policy)
    try:
        yield policy
    finally:
        _POLICY.reset(token)


def allowed_roots(model_path: Path, package_dirs: Sequence[Path]) -> list[Path]:
    """Folders an untrusted model may read from: its folder, that folder's parent, and the package folders."""
    here = model_path.resolve().parent
    return [here, here.parent, *(Path(d).resolve() for d in package_dirs)]


def check_confined(target: Path, roots: Sequence[Path], label: str, what: str) -> None:
    """Refuse a path outside ``roots`` (unless the model is trusted): a one-line ModelLoadError naming it."""
    if model_policy().trust_model:
        return
    real = target.resolve()
    if not any(real == r or r in real.parents for r in roots):
        raise ModelLoadError(
            f"{label}: {what} {str(target)!r} is outside the model's folder and the package folders; "
            "pass --trust-model (trust_model=True) if you trust this file"
        )


#: Largest length [m] a hand model may hold (an origin of 1e308 m would overflow every computation).
MAX_LENGTH = 1e3
MESH_MAX_BYTES = 64 * 2**20
"""Largest mesh or asset file a model may name [bytes] (64 MiB), checked before any library reads it."""
MESH_MAX_TRIANGLES = 1_000_000
"""Most triangles a binary STL file may declare (a 2-million-triangle STL takes gigabytes once loaded)."""


def check_asset_file(path: Path, label: str, what: str = "mesh") -> None:
    """Refuse a mesh (or other asset) file before a parser opens it, trusted model or not.

    Refused: anything but a regular file (a FIFO blocks its reader for ever, a device never ends), a file over
    :data:`MESH_MAX_BYTES`, a binary STL that declares more than :data:`MESH_MAX_TRIANGLES` triangles, and an
    STL, OBJ or COLLADA file with a nan or inf coordinate. Only ``fstat`` is read of other files, and those
    three once within the byte budget (the file is opened non-blocking). A missing file is left to the
    caller, which names it.

    Raises
    ------
    ModelFileError
        One line: ``"<what> of <label> <path>: <reason>"``, the budget named.
    """
    where = f"{what} of {label}"
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        return
    except IsADirectoryError:
        raise ModelFileError(path, "is a folder, not a file", what=where) from None
    except OSError as exc:
        raise ModelFileError(path, f"cannot be opened: {exc.strerror or exc}", what=where) from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ModelFileError(path, "is not a regular file (a FIFO, device or socket)", what=where)
        if st.st_size > MESH_MAX_BYTES:
            raise ModelFileError(
                path, f"is {st.st_size:,} bytes, more than the mesh budget of {MESH_MAX_BYTES:,} bytes", what=where
            )
        suffix = Path(path).suffix.lower()
        data = os.read(fd, st.st_size) if suffix in (".stl", *_TEXT_NUMBERS) else b""
    finally:
        os.close(fd)
    if suffix in _TEXT_NUMBERS:  # OBJ vertex lines, COLLADA float arrays: text, read by assimp
        if not _text_numbers_finite(data, _TEXT_NUMBERS[suffix]):
            raise ModelFileError(path, "has a vertex that is not a finite number (nan or inf)", what=where)
        return
    head = data[:84]
    n = int.from_bytes(head[80:84], "little") if len(head) == 84 else 0
    binary = len(head) == 84 and (not head.startswith(b"solid") or st.st_size == 84 + 50 * n)
    if binary and n > MESH_MAX_TRIANGLES:
        raise ModelFileError(
            path, f"declares {n:,} triangles, more than the mesh budget of {MESH_MAX_TRIANGLES:,}", what=where
        )
    if data and not _stl_finite(data, n if binary else None):
        raise ModelFileError(path, "has a vertex or normal that is not a finite number (nan or inf)", what=where)


def _stl_finite(data: bytes, triangles: int | None) -> bool:
    """Whether every vertex and normal of an STL file's triangles is a finite number.

    Binary (``triangles``: the count the file declares): the whole triangles the file holds, up to that
    count; ASCII (``triangles`` None): every number on its ``vertex`` and ``normal`` lines,
    also where two are glued together (assimp reads ``-0.0nan05`` as -0.0 and nan), as 32-bit floats (what
    the parsers read: ``1e39`` is inf). A parser that meets nan or inf builds bounding volumes of nan
    (coal's eigen solver prints to stderr) or fails later.
    """
    if triangles is not None:
        count = min(triangles, (len(data) - 84) // 50)
        records = np.frombuffer(data, dtype=_STL_TRIANGLE, count=count, offset=84)
        return bool(np.isfinite(records["numbers"]).all())
    return _text_numbers_finite(data, _STL_ASCII_LINES)


def _text_numbers_finite(data: bytes, fields: re.Pattern[bytes]) -> bool:
    """Whether every number in the first group of each match of ``fields`` is finite as a 32-bit float.

    Also where two are glued together (parsers read ``-0.0nan05`` as -0.0 and nan). A file with no
    ``nan``/``inf``, no exponent of 38 or more and no run of 39 digits holds no number beyond float32 (about
    3.4e38): it is accepted without reading its numbers one by one.
    """
    low = data.lower()
    long_digits = b"0" * 39 in data.translate(_DIGITS_AS_ZERO)  # C speed: no regex over every position
    if b"nan" not in low and b"inf" not in low and not _BIG_EXPONENT.search(low) and not long_digits:
        return True
    for field in fields.finditer(data):
        for number in _NUMBER.finditer(field.group(1)):
            if not abs(float(number.group())) <= _FLOAT32_MAX:  # nan, inf or beyond float32
                return False
    return True


_STL_ASCII_LINES = re.compile(rb"(?:vertex|normal)([^\n]*)")
#: Text meshes whose numbers are checked, and where their coordinates stand: OBJ ``v``, ``vn``, ``vt`` lines,
#: COLLADA ``<float_array>`` contents (positions, normals and texture coordinates alike).
_TEXT_NUMBERS = {
    ".obj": re.compile(rb"(?m)^[ \t]*v[nt]?[ \t]([^\n]*)"),
    ".dae": re.compile(rb"<float_array\b[^>]*>([^<]*)<"),
}
_BIG_EXPONENT = re.compile(rb"e\+?0*(?:3[89]|[4-9]\d|\d{3,})")
_DIGITS_AS_ZERO = bytes.maketrans(b"123456789", b"000000000")
_NUMBER = re.compile(rb"[-+]?(?:nan|inf|(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)", re.IGNORECASE)
#: Mesh parsers read STL numbers as 32-bit floats: beyond this, a number becomes inf.
_FLOAT32_MAX = float(np.finfo(np.float32).max)


#: One triangle of a binary STL file: normal and three vertices (12 little-endian float32), attribute.
_STL_TRIANGLE = np.dtype([("numbers", "<f4", (12,)), ("attribute", "<u2")])
