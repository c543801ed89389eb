"""Where dexmanip's model files live: the built-in hands and example-robot-data's share folder."""

from __future__ import annotations

import csv
import functools
from pathlib import Path

from .errors import ModelLoadError


@functools.cache
def models_dir() -> Path:
    """Folder holding dexmanip's own hand models and grasp files.

    A wheel ships them as ``dexmanip/_models``; a source checkout (editable install) keeps them in
    ``models/`` at the project root.
    """
    here = Path(__file__).resolve().parent
    for candidate in (here / "_models", here.parent.parent / "models"):
        if (candidate / "three_finger_hand.urdf.xacro").is_file():
            return candidate
    raise ModelLoadError(
        "dexmanip's built-in models folder was not found (looked for dexmanip/_models and the "
        "project's models/); reinstall dexmanip"
    )


@functools.cache
def example_robot_data_share() -> Path:
    """The ``share`` folder whose ``example-robot-data/robots`` holds example-robot-data's models.

    Found through the installed distribution's file list, so it works in any virtual environment.
    ``package://example-robot-data/...`` URIs resolve against this folder.
    """
    import importlib.metadata

    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise ModelLoadError("example-robot-data is not installed; `pip install example-robot-data`") from exc
    # The RECORD's lines are the distribution's file list (``dist.files``), in the same order; reading the
    # few lines that name a package.xml is much faster than building a path object for each of its
    # thousand files. Without a RECORD (other installers), the file list says.
    record = dist.read_text("RECORD")
    if record:
        lines = [line for line in record.splitlines() if "package.xml" in line]
        paths = [row[0] for row in csv.reader(lines) if row]
    else:
        paths = [str(f) for f in dist.files or []]
    for path in paths:
        parts = Path(path).parts
        if len(parts) >= 3 and parts[-1] == "package.xml" and parts[-2] == "example-robot-data":
            return Path(str(dist.locate_file(path))).resolve().parent.parent
    raise ModelLoadError("example-robot-data is installed but its share folder was not found")


#: Built-in hand names and how to build them: (kind, relative path, finger names -> tip frames).
BUILTIN_HANDS: dict[str, tuple[str, str, dict[str, str] | None]] = {
    "three_finger": (
        "dexmanip",
        "three_finger_hand.urdf.xacro",
        {"f1": "f1_tip", "f2": "f2_tip", "f3": "f3_tip"},
    ),
    "allegro_right": (
        "example-robot-data",
        "example-robot-data/robots/allegro_hand_description/urdf/allegro_right_hand.urdf",
        {
            "index": "link_3.0_tip",
            "middle": "link_7.0_tip",
            "ring": "link_11.0_tip",
            "thumb": "link_15.0_tip",
        },
    ),
    "allegro_left": (
        "example-robot-data",
        "example-robot-data/robots/allegro_hand_description/urdf/allegro_left_hand.urdf",
        {
            "index": "link_3.0_tip",
            "middle": "link_7.0_tip",
            "ring": "link_11.0_tip",
            "thumb": "link_15.0_tip",
        },
    ),
}


def builtin_path(name: str) -> tuple[Path, dict[str, str] | None]:
    """Path of a built-in hand's model file and its finger names (finger -> tip frame)."""
    kind, rel, fingers = BUILTIN_HANDS[name]
    base = models_dir() if kind == "dexmanip" else example_robot_data_share()
    path = base / rel
    if not path.is_file():
        raise ModelLoadError(f"built-in hand {name!r}: model file {rel} is missing from {kind}")
    return path, fingers
