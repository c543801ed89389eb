"""The expansion cache (dexmanip.hand.cache.ExpansionCache, used through dexmanip.hand.expansions).

- A second load of the same xacro or MJCF file, in a fresh hand cache, starts no sandbox child and gives
  the same model; a changed include, YAML or mesh file, or changed xacro args, expand again.
- The folder and its entries are private (0700 / 0600); a folder others may write, an entry others may
  read, a link or an entry whose body does not match its digest is not used.
- Nothing is stored for a trusted xacro file, for a failed expansion, with ``cache=False`` or with
  ``DEXMANIP_CACHE_DIR=""``.
"""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path

import numpy as np
import pytest
from conftest import MODELS

import dexmanip
from dexmanip import sandbox
from dexmanip.errors import ModelLoadError
from dexmanip.hand import ModelPolicy, using_policy
from dexmanip.hand import cache as cache_module
from dexmanip.hand.cache import EXPANSION_CACHE, HAND_CACHE, ExpansionCache

ALLEGRO_MJCF = MODELS / "hands" / "wonik_allegro" / "right_hand.xml"
HAND = """<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="reach" default="0.05"/>
  <xacro:include filename="parts.xacro"/>
  <xacro:property name="conf" value="${xacro.load_yaml('conf.yaml')}"/>
  <link name="base"/>
  <link name="tip"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="tip"/><axis xyz="0 0 1"/>
    <limit lower="${conf['lower']}" upper="1" effort="1" velocity="1"/></joint>
  <link name="pad"/>
  <joint name="f" type="fixed"><parent link="tip"/><child link="pad"/>
    <origin xyz="${$(arg reach) + offset} 0 0"/></joint>
</robot>
"""
PARTS = '<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:property name="offset" value="{}"/></robot>'


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("DEXMANIP_CACHE_DIR", str(folder))
    monkeypatch.setattr(cache_module, "SETTLE_SECONDS", 0.0)  # the files a test writes count as settled at once
    HAND_CACHE.clear()
    yield folder
    HAND_CACHE.clear()


@pytest.fixture
def runs(monkeypatch):
    """The requests the sandbox ran (its kinds), counted at the sandbox's one entry point."""
    kinds: list[str] = []
    real = sandbox._run

    def counting(request, **kw):
        kinds.append(request["kind"])
        return real(request, **kw)

    monkeypatch.setattr(sandbox, "_run", counting)
    return kinds


def _xacro_hand(folder: Path, offset: float = 0.01, lower: float = -1.0) -> Path:
    folder.mkdir(exist_ok=True)
    (folder / "parts.xacro").write_text(PARTS.format(offset))
    (folder / "conf.yaml").write_text(f"lower: {lower}\n")
    path = folder / "hand.urdf.xacro"
    path.write_text(HAND)
    return path


def _pad_x(hand: dexmanip.Hand) -> float:
    return float(hand.model.frames[hand.model.getFrameId("pad")].placement.translation[0])


def _tips(hand: dexmanip.Hand, q: np.ndarray) -> dict[str, list[float]]:
    return {name: p.tolist() for name, p in hand.fingertip_positions(q).items()}


def _reload(path: Path, **kw) -> dexmanip.Hand:
    HAND_CACHE.clear()  # a fresh process's view: only the disk cache is left
    return dexmanip.load_hand(path, **kw)


def test_a_xacro_file_expanded_once_is_reused_without_a_child(cache_dir, runs, tmp_path):
    path = _xacro_hand(tmp_path / "m")
    first = _reload(path)
    assert runs == ["xacro"]
    second = _reload(path)
    assert runs == ["xacro"]  # no second expansion: the entry held
    assert second is not first
    assert _pad_x(second) == _pad_x(first) == pytest.approx(0.06)
    assert np.array_equal(second.lower_limits, first.lower_limits)
    entries = list(cache_dir.glob("*.entry"))
    assert len(entries) == 1
    assert stat.S_IMODE(cache_dir.stat().st_mode) == 0o700
    assert stat.S_IMODE(entries[0].stat().st_mode) == 0o600


@pytest.mark.parametrize("change", ["include", "yaml", "main", "args"])
def test_a_changed_input_expands_again(cache_dir, runs, tmp_path, change):
    path = _xacro_hand(tmp_path / "m")
    assert _pad_x(_reload(path)) == pytest.approx(0.06)
    kw: dict[str, object] = {}
    if change == "include":
        (path.parent / "parts.xacro").write_text(PARTS.format(0.02))
    elif change == "yaml":
        (path.parent / "conf.yaml").write_text("lower: -0.5\n")
    elif change == "main":
        path.write_text(HAND.replace('effort="1"', 'effort="2"'))
    else:
        kw = {"reach": 0.07}
    hand = _reload(path, **kw)
    assert runs == ["xacro", "xacro"]
    expected = {"include": (0.07, -1.0), "yaml": (0.06, -0.5), "main": (0.06, -1.0), "args": (0.08, -1.0)}[change]
    assert (_pad_x(hand), float(hand.lower_limits[0])) == pytest.approx(expected)


def test_an_mjcf_compile_is_reused_and_a_changed_mesh_compiles_again(cache_dir, runs, tmp_path):
    folder = tmp_path / "allegro"
    shutil.copytree(ALLEGRO_MJCF.parent, folder)
    path = folder / ALLEGRO_MJCF.name
    first = _reload(path)
    second = _reload(path)
    assert runs == ["mjcf"]
    assert second.model.nq == first.model.nq == 16
    assert [f.name for f in second.model.frames] == [f.name for f in first.model.frames]
    q = 0.5 * (first.lower_limits + first.upper_limits)
    assert _tips(second, q) == _tips(first, q)
    mesh = sorted((folder / "assets").glob("*.stl"))[0]
    data = mesh.read_bytes()
    mesh.write_bytes(b"changed" + data[7:])  # a binary STL's 80-byte header: same shape, other bytes
    _reload(path)
    assert runs == ["mjcf", "mjcf"]


def test_an_expansion_of_files_just_written_is_not_stored(cache_dir, runs, tmp_path, monkeypatch):
    monkeypatch.setattr(cache_module, "SETTLE_SECONDS", 2.0)
    path = _xacro_hand(tmp_path / "m")  # written less than 2 s ago: they may have changed as they were read
    _reload(path)
    assert not list(cache_dir.glob("*.entry"))
    _reload(path)
    assert runs == ["xacro", "xacro"]


def test_nothing_is_cached_without_the_cache(cache_dir, runs, tmp_path, monkeypatch):
    path = _xacro_hand(tmp_path / "m")
    _reload(path, cache=False)
    _reload(path, cache=False)
    assert runs == ["xacro", "xacro"] and not list(cache_dir.glob("*.entry"))
    with using_policy(ModelPolicy(trust_model=True)):  # a trusted file may read anything: never cached
        _reload(path)
        _reload(path)
    assert runs == ["xacro"] * 4 and not list(cache_dir.glob("*.entry"))
    monkeypatch.setenv("DEXMANIP_CACHE_DIR", "")
    _reload(path)
    _reload(path)
    assert runs == ["xacro"] * 6 and EXPANSION_CACHE.folder() is None


def test_a_failed_expansion_is_not_stored(cache_dir, runs, tmp_path):
    path = _xacro_hand(tmp_path / "m")
    path.write_text(HAND.replace("conf.yaml", "../../outside.yaml"))
    for _ in range(2):
        with pytest.raises(ModelLoadError, match="outside the model's folder"):
            _reload(path)
    assert runs == ["xacro", "xacro"] and not list(cache_dir.glob("*.entry"))


def _stored(folder: Path) -> tuple[ExpansionCache, dict[str, str], Path]:
    cache = ExpansionCache()
    request = {"kind": "test", "n": 1}
    source = folder / "input.txt"
    source.write_text("v1")
    cache.put(request, {"text": "expanded"}, files=[str(source)])
    return cache, request, source


def test_an_entry_holds_only_while_its_facts_do(cache_dir, tmp_path):
    cache, request, source = _stored(tmp_path)
    assert cache.get(request).result == {"text": "expanded"}
    assert cache.get({"kind": "test", "n": 2}) is None  # another request: another key
    source.write_text("v2")
    assert cache.get(request) is None
    source.write_text("v1")
    assert cache.get(request) is not None
    source.unlink()
    assert cache.get(request) is None
    listed = tmp_path / "listed"
    listed.mkdir()
    cache.put(request, {"text": "x"}, folders=[str(listed)])
    assert cache.get(request) is not None
    (listed / "new.xacro").write_text("")  # a glob would match one more file
    assert cache.get(request) is None


def test_an_entry_others_could_change_is_not_used(cache_dir, tmp_path):
    cache, request, _ = _stored(tmp_path)
    (entry,) = cache_dir.glob("*.entry")
    data = entry.read_bytes()
    entry.chmod(0o644)  # readable by others
    assert cache.get(request) is None
    entry.chmod(0o600)
    assert cache.get(request) is not None
    head, _, body = data.partition(b"\n")
    entry.write_bytes(head + b"\n" + body + b"tampered")  # the body no longer matches its digest
    assert cache.get(request) is None
    entry.unlink()
    target = tmp_path / "elsewhere.entry"
    target.write_bytes(data)
    target.chmod(0o600)
    entry.symlink_to(target)  # a link: not followed
    assert cache.get(request) is None


def test_a_folder_others_may_write_is_not_used(cache_dir, tmp_path):
    cache, request, _ = _stored(tmp_path)
    assert cache.get(request) is not None
    os.chmod(cache_dir, 0o777)
    assert cache.folder() is None and cache.get(request) is None
    os.chmod(cache_dir, 0o700)
    assert cache.get(request) is not None
    cache.clear()
    assert cache.get(request) is None and not list(cache_dir.glob("*.entry"))


def test_the_built_in_hand_expands_from_the_cache(cache_dir, monkeypatch):
    fresh = _reload("three_finger")
    assert len(list(cache_dir.glob("*.entry"))) == 1
    import xacro

    def fail(*args, **kwargs):
        raise AssertionError("xacro ran although its expansion was cached")

    monkeypatch.setattr(xacro, "process_file", fail)
    cached = _reload("three_finger")
    assert cached.model.nq == fresh.model.nq == 9
    q = 0.5 * (fresh.lower_limits + fresh.upper_limits)
    assert _tips(cached, q) == _tips(fresh, q)


def test_a_fifo_in_place_of_an_input_is_a_miss_not_a_hang(cache_dir, tmp_path):
    cache, request, source = _stored(tmp_path)
    source.unlink()
    os.mkfifo(source)  # opening it to read would wait for a writer
    assert cache.get(request) is None
    (entry,) = cache_dir.glob("*.entry")
    entry.unlink()
    os.mkfifo(entry, 0o600)  # an entry that is a FIFO: not waited on either
    assert cache.get(request) is None


def test_the_mjcf_text_check_names_every_file_or_none(tmp_path):
    from dexmanip.hand.mjcf_text import check_mjcf_text

    files = check_mjcf_text(ALLEGRO_MJCF, "allegro")
    assert files is not None and files[0] == str(ALLEGRO_MJCF.resolve())
    meshes = {p.name for p in (ALLEGRO_MJCF.parent / "assets").glob("*.stl")}
    named = {Path(f).name for f in files[1:]}
    assert named and named <= meshes  # the meshes the file names, each resolved to an existing file
    cube = tmp_path / "cube.xml"  # a cube texture's six files: not accounted for, so never cached
    cube.write_text(
        '<mujoco><asset><texture name="t" type="cube" fileright="r.png"/></asset>'
        '<worldbody><body name="b"><geom size="0.1"/></body></worldbody></mujoco>'
    )
    assert check_mjcf_text(cube, "cube") is None
