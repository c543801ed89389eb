"""Untrusted files: bounded reads, strict UTF-8, YAML and XML parsed within budgets; one-line package errors."""

from __future__ import annotations

import inspect
import os
import random
import sys
import time
import tracemalloc
import xml.etree.ElementTree as ET

import pytest
import yaml
from conftest import MODELS
from hypothesis import given, settings
from hypothesis import strategies as st

from dexmanip.errors import (
    DataFileError,
    DexmanipError,
    GraspSpecError,
    InputFileError,
    ModelFileError,
    ModelLoadError,
)
from dexmanip.untrusted import (
    YAML_MAX_DEPTH,
    load_yaml,
    load_yaml_file,
    parse_xml,
    parse_xml_file,
    read_text,
    snippet,
)

GRASP_WITH_ANCHORS = """\
name: anchored
hand: three_finger
object: {shape: sphere, radius: 0.02, position: &origin [0.0, 0.0, 0.05]}
defaults: &tip {link: f1_tip, point: [0.01, 0.0, 0.0]}
contacts:
  - {<<: *tip, name: c1}
  - {<<: *tip, name: c2, link: f2_tip}
  - {name: c3, link: f3_tip, point: *origin}
joints: {f1: &q [0.0, 0.5, 1.5], f2: *q, f3: *q}
"""


def one_line(exc: BaseException) -> str:
    text = str(exc)
    assert "\n" not in text and "\r" not in text
    assert all(c.isprintable() for c in text)
    return text


def write(tmp_path, data: bytes, name: str = "g.yaml"):
    path = tmp_path / name
    path.write_bytes(data)
    return path


def billion_laughs(levels: int = 9, width: int = 9) -> str:
    lines = [f"lol_level_0: &lol_level_0 [{', '.join(['lollollol'] * width)}]"]
    for i in range(1, levels + 1):
        lines.append(f"lol_level_{i}: &lol_level_{i} [{', '.join([f'*lol_level_{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- read_text
def test_reads_utf8_and_drops_a_utf8_bom(tmp_path):
    path = write(tmp_path, "\ufeffname: café\n".encode())
    assert read_text(path, what="grasp file", kind="data") == "name: café\n"


def test_binary_file_looks_binary(tmp_path):
    path = write(tmp_path, b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)), "picture.yaml")
    with pytest.raises(DataFileError, match=r"grasp file .*picture\.yaml:3: looks binary: NUL byte at byte offset 8"):
        read_text(path, what="grasp file", kind="data")


def test_latin1_names_offset_and_line_and_shows_little(tmp_path):
    secret = "x" * 100
    text = f"name: ok\ncomment: {secret} café here\n".encode("latin-1")
    path = write(tmp_path, text)
    with pytest.raises(DataFileError) as info:
        read_text(path, what="grasp file", kind="data")
    msg = one_line(info.value)
    offset = text.index(b"\xe9")
    assert f"byte 0xe9 at byte offset {offset}" in msg
    assert f"{path}:2:" in msg and "save the file as UTF-8" in msg
    assert secret not in msg and "x" * 41 not in msg  # at most 40 characters of the file
    assert "caf'" in msg
    assert isinstance(info.value, GraspSpecError) and info.value.field == "(file)"


@pytest.mark.parametrize(
    ("encoding", "name"),
    [
        ("utf-16", "UTF-16 \\(little-endian\\) byte-order mark"),
        ("utf-32", "UTF-32 \\(little-endian\\) byte-order mark"),
        ("utf-16-be", "NUL byte at byte offset 0"),  # no byte-order mark: the NUL bytes give it away
    ],
)
def test_utf16_and_utf32_refused(tmp_path, encoding, name):
    path = write(tmp_path, "name: x\n".encode(encoding))
    with pytest.raises(DataFileError, match=rf"looks binary: .*{name}") as info:
        read_text(path, what="grasp file", kind="data")
    one_line(info.value)


def test_nul_byte_in_text(tmp_path):
    path = write(tmp_path, b"name: a\nhand: b\x00c\n")
    with pytest.raises(DataFileError, match=r":2: looks binary: NUL byte at byte offset 15"):
        read_text(path, what="grasp file", kind="data")


def test_oversize_checked_before_reading(tmp_path):
    path = write(tmp_path, b"a: 1\n" * 100)
    with pytest.raises(DataFileError, match=r"is 500 bytes, more than the limit of 64 bytes"):
        read_text(path, what="grasp file", kind="data", max_bytes=64)
    assert read_text(path, what="grasp file", kind="data", max_bytes=500).count("\n") == 100


def test_model_kind_is_a_model_load_error(tmp_path):
    path = write(tmp_path, b"<robot>\xff</robot>", "hand.urdf")
    with pytest.raises(ModelFileError) as info:
        read_text(path, what="URDF", kind="model")
    assert isinstance(info.value, ModelLoadError) and isinstance(info.value, InputFileError)
    assert not isinstance(info.value, GraspSpecError)
    assert one_line(info.value).startswith(f"URDF {path}:1: not UTF-8 text: byte 0xff at byte offset 7")


def test_missing_folder_and_fifo(tmp_path):
    with pytest.raises(DataFileError, match=r"nope\.yaml: not found"):
        read_text(tmp_path / "nope.yaml", what="grasp file", kind="data")
    with pytest.raises(DataFileError, match=r"is a folder, not a file"):
        read_text(tmp_path, what="grasp file", kind="data")
    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "pipe.yaml"
        os.mkfifo(fifo)
        with pytest.raises(DataFileError, match=r"not a regular file"):  # and does not hang
            read_text(fifo, what="grasp file", kind="data")


def test_proc_file_with_zero_size_is_still_bounded():
    path = "/proc/self/status"
    if not os.path.exists(path):
        pytest.skip("no /proc")
    assert os.stat(path).st_size == 0
    with pytest.raises(DataFileError, match=r"more than the limit of 16 bytes"):
        read_text(path, what="status", kind="data", max_bytes=16)


def test_control_characters_in_the_path_are_not_echoed(tmp_path):
    with pytest.raises(DataFileError) as info:
        read_text(tmp_path / "bad\nname\x1b[31m.yaml", what="grasp file", kind="data")
    assert "bad?name?[31m.yaml: not found" in one_line(info.value)
    assert info.value.path.endswith("bad\nname\x1b[31m.yaml")  # the field keeps the real path


def test_snippet_is_bounded_and_printable():
    shown = snippet("a\tb\x00" + "z" * 100)
    assert shown.startswith("'a?b?") and len(shown) == 42 and shown.endswith("...'")


# ---------------------------------------------------------------------- load_yaml
def test_valid_grasp_with_anchors_and_merges_matches_safe_load():
    data = load_yaml(GRASP_WITH_ANCHORS, label="g.yaml")
    assert data == yaml.safe_load(GRASP_WITH_ANCHORS)
    assert data["contacts"][1] == {"link": "f2_tip", "point": [0.01, 0.0, 0.0], "name": "c2"}
    assert data["contacts"][2]["point"] == [0.0, 0.0, 0.05]


@pytest.mark.parametrize("path", sorted(MODELS.glob("**/*.yaml")), ids=lambda p: p.name)
def test_shipped_yaml_files_match_safe_load(path):
    assert load_yaml_file(path, what="YAML file") == yaml.safe_load(path.read_text())


def test_scalars_match_safe_load():
    text = "a: 0x1f\nb: 1_000\nc: 1:20\nd: .inf\ne: ~\nf: 2001-12-14\ng: '007'\nh: !!str 12\ni: !!float '1'\nj: ''\n"
    assert load_yaml(text, label="s.yaml") == yaml.safe_load(text)
    assert load_yaml("", label="empty.yaml") is None
    assert load_yaml("# only a comment\n", label="c.yaml") is None


def test_deep_flow_nesting_fails_with_the_limit():
    text = "[" * 20_000 + "]" * 20_000
    with pytest.raises(DataFileError, match=rf"nesting deeper than {YAML_MAX_DEPTH} levels") as info:
        load_yaml(text, label="deep.yaml")
    one_line(info.value)


def test_nesting_just_over_our_limit_and_just_within():
    with pytest.raises(DataFileError, match=r"deep\.yaml:1:65: nesting deeper than 64 levels"):
        load_yaml("[" * 65 + "]" * 65, label="deep.yaml")
    value = load_yaml("[" * 64 + "]" * 64, label="ok.yaml")
    depth = 0
    while isinstance(value, list):
        depth += 1
        value = value[0] if value else None
    assert depth == 64


def test_block_nesting_fails_too():
    text = "".join("  " * i + "a:\n" for i in range(200)) + "  " * 200 + "b\n"
    with pytest.raises(DataFileError, match=r"nesting deeper than 64 levels"):
        load_yaml(text, label="deep.yaml")


def test_alias_cannot_smuggle_depth():
    inner = "[" * 40 + "]" * 40
    text = f"a: &deep {inner}\nb: {'[' * 30}*deep{']' * 30}\n"
    with pytest.raises(DataFileError, match=r"alias \*deep makes the nesting deeper than 64 levels"):
        load_yaml(text, label="smuggle.yaml")


def test_billion_laughs_fails_fast_without_memory():
    bomb = billion_laughs()
    assert 1_000 < len(bomb) < 1_600 and bomb.count("*") == 81  # few aliases, 9**10 strings once expanded
    tracemalloc.start()
    try:
        t0 = time.perf_counter()
        with pytest.raises(DataFileError, match=r"more than 1,000,000 nodes once aliases are expanded") as info:
            load_yaml(bomb, label="bomb.yaml")
        elapsed = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert elapsed < 1.0
    assert peak < 50 * 1024 * 1024
    assert one_line(info.value).startswith("bomb.yaml:")


def test_alias_count_budget():
    text = "a: &a 1\nb: [" + ", ".join(["*a"] * 101) + "]\n"
    with pytest.raises(DataFileError, match=r"more than 100 aliases"):
        load_yaml(text, label="many.yaml")
    assert len(load_yaml(text, label="many.yaml", max_aliases=101)["b"]) == 101


def test_duplicate_key_names_key_and_both_lines():
    text = "name: a\nobject:\n  radius: 0.02\n  shape: sphere\n  radius: 0.03\n"
    with pytest.raises(DataFileError) as info:
        load_yaml(text, label="g.yaml", what="grasp file")
    msg = one_line(info.value)
    assert msg == "grasp file g.yaml:5:3: duplicate key 'radius' (first at line 3); a key may appear once in a mapping"
    assert (info.value.line, info.value.column) == (5, 3)


def test_merge_keys_are_not_duplicates_but_two_merges_are():
    assert load_yaml("b: &b {x: 1}\nc: {<<: *b, x: 2}\n", label="m.yaml")["c"] == {"x": 2}
    with pytest.raises(DataFileError, match=r"duplicate key '<<'"):
        load_yaml("b: &b {x: 1}\nc: {<<: *b, <<: *b}\n", label="m.yaml")
    with pytest.raises(DataFileError, match=r"merge key \(<<\) needs a mapping"):
        load_yaml("c: {<<: 3}\n", label="m.yaml")


@pytest.mark.parametrize(
    ("text", "shown"),
    [("yes: 1\n", "'yes' is read as bool True"), ("1: x\n", "'1' is read as int 1"), ("~: x\n", "'~'")],
)
def test_non_string_keys_refused(text, shown):
    with pytest.raises(DataFileError, match=rf"key {shown}.*not a string; quote it"):
        load_yaml(text, label="k.yaml")
    assert load_yaml(text, label="k.yaml", string_keys=False) == yaml.safe_load(text)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "a: !!python/object/apply:os.system ['true']\n",
            r"tag '!!python/object/apply:os.system' on a list is not supported",
        ),
        ("a: !!set {x: null}\n", r"tag '!!set' on a mapping is not supported"),
        ("a: !custom 1\n", r"tag '!custom' is not supported"),
        ("a: !!int abc\n", r"'abc' is not a valid int"),
        ("a: " + "9" * 5000 + "\n", r"is not a valid int"),
        ("a: &x [1, *x]\n", r"alias \*x is inside the collection &x"),
        ("a: *nowhere\n", r"alias \*nowhere names no anchor"),
        ("a: &x 1\nb: &x 2\n", r"anchor &x is defined twice \(first at line 1\)"),
        ("? [1, 2]\n: x\n", r"a list or mapping as a mapping key"),
        ("a: 1\n---\nb: 2\n", r"k\.yaml:2:1: expected one YAML document"),
        ("a: [1, 2\n", r"not valid YAML: did not find expected ',' or '\]'"),
        ("a: b: c\n", r"k\.yaml:1:5: not valid YAML: mapping values are not allowed"),
        ("a: \x07\n", r"not valid YAML: character #x0007"),
    ],
)
def test_bad_yaml_gives_one_line(text, match):
    with pytest.raises(DataFileError, match=match) as info:
        load_yaml(text, label="k.yaml")
    one_line(info.value)


def test_kind_model_for_yaml():
    with pytest.raises(ModelFileError):
        load_yaml("a: [", label="hand.yaml", kind="model")


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda children: st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=10), children, max_size=5),
    max_leaves=40,
)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(JSON)
def test_round_trip_of_json_like_data(obj):
    text = yaml.safe_dump(obj)
    assert load_yaml(text, label="h.yaml") == obj
    flow = yaml.safe_dump(obj, default_flow_style=True)
    assert load_yaml(flow, label="h.yaml") == obj


# ---------------------------------------------------------------------- parse_xml
URDF = """<?xml version="1.0"?>
<!DOCTYPE robot>
<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- a comment -->
  <link name="a"/><link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint>
  <xacro:property name="p" value="1"/>
</robot>
"""


def test_valid_xml_equals_elementtree():
    root = parse_xml(URDF, label="r.urdf")
    assert isinstance(root, ET.Element)
    assert ET.tostring(root) == ET.tostring(ET.fromstring(URDF))
    assert [e.tag for e in root][-1] == "{http://www.ros.org/wiki/xacro}property"


@pytest.mark.parametrize("path", sorted(MODELS.glob("*.x*")), ids=lambda p: p.name)
def test_shipped_models_equal_elementtree(path):
    assert ET.tostring(parse_xml_file(path, what="model")) == ET.tostring(ET.parse(path).getroot())


def test_deep_xml_fails_with_the_limit_named():
    text = "<a>" * 100_000 + "</a>" * 100_000
    t0 = time.perf_counter()
    with pytest.raises(ModelFileError, match=r"URDF deep\.urdf:1:\d+: elements nested deeper than 256 levels"):
        parse_xml(text, label="deep.urdf", what="URDF")
    assert time.perf_counter() - t0 < 1.0
    assert parse_xml("<a>" * 256 + "</a>" * 256, label="ok.urdf").tag == "a"


def test_element_count_limit():
    text = "<r>\n" + "<a/>\n" * 1_000 + "</r>"
    with pytest.raises(ModelFileError, match=r"many\.xml:1001:\d+: more than 1,000 elements"):
        parse_xml(text, label="many.xml", max_elements=1_000)


def test_xml_entity_bomb_is_refused():
    entities = ['<!ENTITY lol "lol">'] + [
        f'<!ENTITY lol{i} "{("&lol" + str(i - 1) + ";") * 10 if i > 1 else "&lol;" * 10}">' for i in range(1, 10)
    ]
    bomb = '<?xml version="1.0"?>\n<!DOCTYPE lolz [\n' + "\n".join(entities) + "\n]>\n<lolz>&lol9;</lolz>\n"
    with pytest.raises(ModelFileError, match=r"bomb\.urdf:3:\d+: entity declarations are not allowed \(entity 'lol'\)"):
        parse_xml(bomb, label="bomb.urdf")


def test_external_entity_is_refused(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("top secret")
    text = f'<!DOCTYPE r [<!ENTITY x SYSTEM "file://{secret}">]><r>&x;</r>'
    with pytest.raises(ModelFileError, match=r"entity declarations are not allowed") as info:
        parse_xml(text, label="ext.urdf")
    assert "top secret" not in str(info.value)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("<robot>\n<link name='a'></robot>", r"bad\.urdf:2:\d+: malformed XML: mismatched tag"),
        ("", r"malformed XML: no element found"),
        ("<a>\ud800</a>", r"malformed XML: UnicodeEncodeError"),
        ("<a/><b/>", r"malformed XML: junk after document element"),
    ],
)
def test_malformed_xml_one_line(text, match):
    with pytest.raises(ModelFileError, match=match) as info:
        parse_xml(text, label="bad.urdf")
    one_line(info.value)


def test_xml_data_kind():
    with pytest.raises(DataFileError):
        parse_xml("<a>", label="x.xml", kind="data")


# ---------------------------------------------------------------------- fuzz
FUZZ_RUNS = 2_000
FUZZ_TOKENS = [b"&a ", b"*a", b"[", b"]", b"{", b"}", b"<<: ", b"!!", b"!!int ", b"\x00", b"\xff", b"\xe9", b"\n- ",
               b": ", b"---\n", b"? ", b"'", b'"', b"\t", b"<", b">", b"</", b"<!ENTITY a 'b'>", b"&a;", b"<!DOCTYPE ",
               b"]]>", b"<![CDATA[", b"\xef\xbb\xbf", b"\xfe\xff", b"\x1b", b"%", b"&#0;", b"\\u0000"]  # fmt: skip


def mutate(rng: random.Random, data: bytes) -> bytes:
    buf = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(5)
        pos = rng.randrange(len(buf) + 1)
        if op == 0 and buf:
            buf[min(pos, len(buf) - 1)] = rng.randrange(256)
        elif op == 1:
            buf[pos:pos] = bytes([rng.randrange(256)])
        elif op == 2 and buf:
            del buf[pos : pos + rng.randint(1, 8)]
        elif op == 3:
            buf[pos:pos] = rng.choice(FUZZ_TOKENS)
        else:
            start = rng.randrange(len(buf) + 1)
            buf[pos:pos] = buf[start : start + rng.randint(1, 40)]
    return bytes(buf)


@pytest.mark.parametrize("kind", ["yaml", "xml"])
def test_fuzzed_files_give_only_package_errors(tmp_path, kind):
    """2,000 seeded mutations of a small valid file: each one parses or raises a one-line DexmanipError."""
    rng = random.Random(20261213 if kind == "yaml" else 20261214)
    seed = (GRASP_WITH_ANCHORS if kind == "yaml" else URDF).encode()
    path = tmp_path / f"fuzz.{kind}"
    ok = failed = 0
    for _ in range(FUZZ_RUNS):
        path.write_bytes(mutate(rng, seed))
        try:
            text = read_text(path, what="fuzz", kind="data")
            if kind == "yaml":
                load_yaml(text, label=str(path))
            else:
                parse_xml(text, label=str(path), kind="data")
            ok += 1
        except DexmanipError as exc:  # anything else fails the test with its traceback
            assert isinstance(exc, DataFileError)
            one_line(exc)
            failed += 1
    assert ok + failed == FUZZ_RUNS
    assert ok > 100 and failed > 100  # the mutations exercised both outcomes


def test_no_recursion_limit_games():
    """The loaders never recurse: they work the same under a tiny recursion limit."""
    old = sys.getrecursionlimit()
    depth = len(inspect.stack(0))
    sys.setrecursionlimit(depth + 40)
    try:
        assert load_yaml("[" * 60 + "]" * 60, label="x") is not None
        assert parse_xml("<a>" * 200 + "</a>" * 200, label="x").tag == "a"
    finally:
        sys.setrecursionlimit(old)
