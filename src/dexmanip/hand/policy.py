"""What a model file may do while it loads: the files it may read and the budgets it must keep.

An untrusted model (the default) may read files only inside its own folder, that folder's parent (the
usual ``urdf/`` + ``meshes/`` layout of a ROS package) and the declared package folders; xacro may not read
the environment or YAML files. ``--trust-model`` lifts that. The budgets (joints, xacro time) are stated
defaults the command line can raise; a model file cannot raise its own.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path

from ..errors import ModelLoadError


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
