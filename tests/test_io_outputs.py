"""Outputs: atomic, never over an input or a user's file, one run per folder, reruns replace their own files."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import subprocess
import sys
import textwrap

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dexmanip.errors import DexmanipError, OutputError
from dexmanip.io.outputs import (
    LOCK_NAME,
    MANIFEST_NAME,
    SAFE_NAME_MAX_BYTES,
    OutputDir,
    atomic_write,
    atomic_writer,
    is_complete,
    read_manifest,
    safe_name,
)

SRC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def one_line(exc: BaseException) -> str:
    text = str(exc)
    assert "\n" not in text and all(c.isprintable() for c in text)
    return text


def leftovers(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".dexmanip-tmp"))


def manifest(folder) -> dict:
    return json.loads((folder / MANIFEST_NAME).read_text())


# ---------------------------------------------------------------------- atomic_write
def test_atomic_write_creates_and_refuses_to_overwrite_without_force(tmp_path):
    target = tmp_path / "table.csv"
    assert atomic_write(target, "a,b\n1,2\n") == target
    assert target.read_text() == "a,b\n1,2\n"
    with pytest.raises(OutputError, match=r"table\.csv: the file exists; pass --force") as info:
        atomic_write(target, b"new")
    one_line(info.value)
    assert target.read_text() == "a,b\n1,2\n"
    atomic_write(target, b"new", force=True)
    assert target.read_bytes() == b"new"
    assert leftovers(tmp_path) == []


def test_same_file_as_input_is_refused_even_with_force(tmp_path):
    source = tmp_path / "X.yaml"
    source.write_text("name: x\n")
    with pytest.raises(OutputError, match=r"X\.yaml: it is an input of this run"):
        atomic_write(source, "overwritten", inputs=[source], force=True)
    assert source.read_text() == "name: x\n"


def test_same_file_through_a_symlink_a_hard_link_and_a_relative_path(tmp_path, monkeypatch):
    source = tmp_path / "in.yaml"
    source.write_text("keep\n")
    link = tmp_path / "link.yaml"
    link.symlink_to(source)
    hard = tmp_path / "hard.yaml"
    os.link(source, hard)
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")
    for target, inputs in [
        (link, [source]),  # the target is a symlink to the input
        (source, [link]),  # the input was given through a symlink
        (hard, [source]),  # a hard link is the same file
        (tmp_path / "in.yaml", ["../in.yaml"]),  # a relative spelling
        ("../sub/../in.yaml", [str(source)]),
    ]:
        with pytest.raises(OutputError, match=r"it is an input of this run"):
            atomic_write(target, "gone", inputs=inputs, force=True)
    assert source.read_text() == "keep\n"


def test_new_file_gets_umask_permissions_and_a_replaced_file_keeps_its_own(tmp_path):
    umask = os.umask(0o022)
    os.umask(umask)
    fresh = atomic_write(tmp_path / "fresh.txt", "x")
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~umask
    kept = tmp_path / "kept.sh"
    kept.write_text("old")
    kept.chmod(0o750)
    atomic_write(kept, "new", force=True)
    assert kept.stat().st_mode & 0o777 == 0o750


@pytest.mark.parametrize(
    ("target", "match"),
    [
        ("/proc/dexmanip_output_test", r"cannot write /proc/dexmanip_output_test: "),
        ("{tmp}/missing/folder/out.csv", r"the folder .*missing/folder does not exist"),
        ("{tmp}", r"it is a folder; give a file name"),
    ],
)
def test_unwritable_targets_give_one_line(tmp_path, target, match):
    target = target.format(tmp=tmp_path)
    if target.startswith("/proc") and not os.path.isdir("/proc"):
        pytest.skip("no /proc")
    with pytest.raises(OutputError, match=match) as info:
        atomic_write(target, "data")
    one_line(info.value)


@pytest.mark.skipif(IS_ROOT, reason="root writes into read-only folders")
def test_read_only_folder(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(OutputError, match=r"permission denied"):
            atomic_write(folder / "out.csv", "x")
    finally:
        folder.chmod(0o755)


def test_streaming_writer_commits_on_success(tmp_path):
    target = tmp_path / "table.parquet"
    table = pa.table({"k": [1, 2, 3]})
    with atomic_writer(target) as f:
        with pq.ParquetWriter(f, table.schema) as writer:
            writer.write_table(table)
        assert not target.exists()  # nothing at the target until the block succeeds
    assert pq.read_table(target).equals(table)
    with atomic_writer(tmp_path / "rows.csv", mode="w") as f:
        f.write("a,b\r\n")
        f.close()  # closed in the block is fine
    assert (tmp_path / "rows.csv").read_bytes() == b"a,b\r\n"


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, RuntimeError])
def test_interrupted_streaming_writer_keeps_the_previous_file(tmp_path, interrupt):
    target = tmp_path / "table.parquet"
    old = pa.table({"k": [10, 20]})
    pq.write_table(old, target)
    before = target.read_bytes()
    with pytest.raises(interrupt):
        with atomic_writer(target, force=True) as f, pq.ParquetWriter(f, old.schema) as writer:
            writer.write_table(pa.table({"k": [1, 2, 3]}))
            raise interrupt()  # Ctrl-C half way
    assert target.read_bytes() == before
    assert pq.read_table(target).equals(old)
    assert leftovers(tmp_path) == []


def test_checks_happen_before_writing(tmp_path):
    target = tmp_path / "user.csv"
    target.write_text("mine")
    entered = False
    with pytest.raises(OutputError):
        with atomic_writer(target):
            entered = True
    assert not entered and target.read_text() == "mine"


# ---------------------------------------------------------------------- safe_name
@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("../../x", "x"),
        ("/abs/path", "abs_path"),
        ("a/b", "a_b"),
        ("a\\b", "a_b"),
        (".hidden", "hidden"),
        ("\x00", "unnamed"),
        ("", "unnamed"),
        ("...", "unnamed"),
        ("paper s1 (hard)", "paper_s1_hard"),
        ("grasp..v2", "grasp.v2"),
        ("-rf", "rf"),
        ("CON", "_CON"),
        ("nul.yaml", "_nul.yaml"),
        ("café_1", "café_1"),
        ("ﬁne", "fine"),  # NFKC
        ("tab\there\nnew", "tab_here_new"),
    ],
)
def test_safe_name(text, expected):
    assert safe_name(text) == expected


def test_safe_name_of_long_names_is_bounded_distinct_and_deterministic():
    a, b = "g" * 299 + "a", "g" * 299 + "b"
    na, nb = safe_name(a), safe_name(b)
    assert len(na.encode()) <= SAFE_NAME_MAX_BYTES and len(nb.encode()) <= SAFE_NAME_MAX_BYTES
    assert na != nb and na == safe_name(a)
    assert safe_name("é" * 300).endswith(safe_name("é" * 300)[-9:]) and len(safe_name("é" * 300).encode()) <= 96
    for name in (na, safe_name("../" * 100), safe_name("\x00" * 300), safe_name("/" + "ä/" * 200)):
        assert name and "/" not in name and ".." not in name and not name.startswith(".")
        assert all(c.isprintable() for c in name)


# ---------------------------------------------------------------------- OutputDir
def run_top_k(folder, k, **kwargs):
    with OutputDir(folder, **kwargs) as out:
        for i in range(1, k + 1):
            out.write(f"sweep_top{i:02d}.yaml", f"rank: {i}\n")
        out.write("candidates.csv", f"k={k}\n")
    return out


def test_rerun_replaces_exactly_its_own_files(tmp_path):
    folder = tmp_path / "out"
    run_top_k(folder, 5)
    (folder / "notes.txt").write_text("the user's own notes")
    assert is_complete(folder)
    run_top_k(folder, 2)
    names = sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))
    assert names == ["candidates.csv", "notes.txt", "sweep_top01.yaml", "sweep_top02.yaml"]
    assert (folder / "candidates.csv").read_text() == "k=2\n"
    assert (folder / "notes.txt").read_text() == "the user's own notes"
    data = manifest(folder)
    assert data["complete"] is True and data["stale"] == {}
    assert list(data["files"]) == ["sweep_top01.yaml", "sweep_top02.yaml", "candidates.csv"]
    assert read_manifest(folder).files == ("sweep_top01.yaml", "sweep_top02.yaml", "candidates.csv")
    assert is_complete(folder)


def test_existing_user_file_is_protected_without_force(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "candidates.csv").write_text("user data")
    with pytest.raises(OutputError, match=r"candidates\.csv: it exists and was not written by dexmanip") as info:
        run_top_k(folder, 1)
    one_line(info.value)
    assert (folder / "candidates.csv").read_text() == "user data"
    assert manifest(folder)["complete"] is False
    assert not is_complete(folder)
    run_top_k(folder, 1, force=True)
    assert (folder / "candidates.csv").read_text() == "k=1\n"
    run_top_k(folder, 1)  # now it is dexmanip's, no force needed
    assert is_complete(folder)


def test_a_file_changed_since_the_last_run_is_the_users(tmp_path):
    folder = tmp_path / "out"
    run_top_k(folder, 3)
    (folder / "sweep_top03.yaml").write_text("rank: 3\n# my edit\n")
    (folder / "sweep_top02.yaml").write_text("rank: 2\n# my edit\n")
    with pytest.raises(OutputError, match=r"sweep_top02\.yaml: it was changed since dexmanip wrote it"):
        run_top_k(folder, 3)  # top02 would be overwritten
    run_top_k(folder, 1)  # top02 and top03 would be removed, but they were edited: kept, and now the user's
    for name in ("sweep_top02.yaml", "sweep_top03.yaml"):
        assert (folder / name).read_text().endswith("# my edit\n")
    assert list(manifest(folder)["files"]) == ["sweep_top01.yaml", "candidates.csv"]
    with pytest.raises(OutputError, match=r"sweep_top02\.yaml: it exists and was not written by dexmanip"):
        run_top_k(folder, 2)


def test_inputs_in_the_folder_are_never_written_or_removed(tmp_path):
    folder = tmp_path / "out"
    run_top_k(folder, 3)
    base = folder / "sweep_top03.yaml"  # a previous output used as this run's input
    with pytest.raises(OutputError, match=r"it is an input of this run"):
        with OutputDir(folder, inputs=[base], force=True) as out:
            out.write("sweep_top03.yaml", "x")
    assert base.read_text() == "rank: 3\n"
    run_top_k(folder, 1, inputs=[base])  # would remove top03 as stale: it is an input, so it stays
    assert base.read_text() == "rank: 3\n"
    assert "sweep_top03.yaml" not in manifest(folder)["files"]


def test_exception_mid_run_keeps_the_previous_file_and_says_incomplete(tmp_path):
    folder = tmp_path / "out"
    with OutputDir(folder) as out:
        out.write("table.csv", "old complete table\n")
        out.write("summary.yaml", "old\n")
    with pytest.raises(RuntimeError, match="solver blew up"):
        with OutputDir(folder) as out:
            out.write("summary.yaml", "new\n")
            with out.writer("table.csv") as f:
                f.write(b"partial row 1\n")
                raise RuntimeError("solver blew up")
    assert (folder / "table.csv").read_text() == "old complete table\n"
    assert (folder / "summary.yaml").read_text() == "new\n"
    data = manifest(folder)
    assert data["complete"] is False
    assert list(data["files"]) == ["summary.yaml"]  # what was written so far
    assert list(data["stale"]) == ["table.csv"]  # still dexmanip's: the next run may replace it
    assert not is_complete(folder)
    assert leftovers(folder) == []
    with OutputDir(folder) as out:  # the rerun owns both files, no force needed
        out.write("table.csv", "rerun\n")
        out.write("summary.yaml", "rerun\n")
    assert is_complete(folder)


def test_keyboard_interrupt_in_a_streamed_table(tmp_path):
    folder = tmp_path / "out"
    old = pa.table({"score": [0.5, 0.7]})
    with OutputDir(folder) as out:
        with out.writer("candidates.parquet") as f:
            pq.write_table(old, f)
    with pytest.raises(KeyboardInterrupt):
        with OutputDir(folder) as out:
            with out.writer("candidates.parquet") as f, pq.ParquetWriter(f, old.schema) as writer:
                for i in range(5):
                    writer.write_table(pa.table({"score": [float(i)]}))
                    if i == 2:
                        raise KeyboardInterrupt
    assert pq.read_table(folder / "candidates.parquet").equals(old)
    assert not is_complete(folder)
    assert leftovers(folder) == []


def test_second_claim_in_the_same_process_is_refused(tmp_path):
    folder = tmp_path / "out"
    with OutputDir(folder):
        with pytest.raises(OutputError, match=rf"is in use by another dexmanip run \(pid {os.getpid()}\)") as info:
            with OutputDir(folder):
                pass
        one_line(info.value)
    with OutputDir(folder) as again:  # released on exit
        again.write("a.txt", "a")


def test_concurrent_run_in_another_process_is_refused(tmp_path):
    folder = tmp_path / "out"
    script = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {SRC!r})
        from dexmanip.io.outputs import OutputDir
        with OutputDir({str(folder)!r}) as out:
            out.write("theirs.csv", "x")
            print("claimed", flush=True)
            sys.stdin.readline()
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "claimed"
        with pytest.raises(OutputError, match=rf"in use by another dexmanip run \(pid {proc.pid}\)"):
            run_top_k(folder, 1)
    finally:
        proc.communicate("\n", timeout=30)
    assert proc.returncode == 0
    run_top_k(folder, 1)
    assert not (folder / "theirs.csv").exists()  # the other run's file was stale for this one


def test_a_killed_run_records_only_what_it_finished_writing(tmp_path):
    # a record is the digest of a written file, entered after the file: a run killed mid-write leaves no
    # placeholder (an earlier version wrote "half.csv": null, which later made any file of that name "ours")
    folder = tmp_path / "out"
    with OutputDir(folder) as out:
        out.write("done.csv", "0")
    script = textwrap.dedent(
        f"""
        import os, sys
        sys.path.insert(0, {SRC!r})
        from dexmanip.io.outputs import OutputDir
        out = OutputDir({str(folder)!r}).__enter__()
        with out.writer("done.csv") as f:  # rewriting its own file
            f.write(b"half")
            os._exit(9)  # killed mid-write: no cleanup at all
        """
    )
    assert subprocess.run([sys.executable, "-c", script], check=False).returncode == 9
    assert (folder / "done.csv").read_text() == "0"
    assert manifest(folder)["files"] == {} and list(manifest(folder)["stale"]) == ["done.csv"]
    script = script.replace('with out.writer("done.csv")', 'out.write("done.csv", "1")\nwith out.writer("half.csv")')
    assert subprocess.run([sys.executable, "-c", script], check=False).returncode == 9
    assert list(manifest(folder)["files"]) == ["done.csv"]
    assert manifest(folder)["files"]["done.csv"]["sha256"] == hashlib.sha256(b"1").hexdigest()
    assert len(list(folder.glob(".*.dexmanip-tmp"))) == 1
    assert not is_complete(folder)
    with OutputDir(folder) as out:  # no force: both names are dexmanip's
        assert leftovers(folder) == []  # the killed run's temporary file is removed
        out.write("done.csv", "2")
        out.write("half.csv", "2")
    assert is_complete(folder)


@pytest.mark.parametrize(
    "name",
    ["../x", "/abs/x", "a/../../b", "a//b", "./a", ".dexmanip-manifest.json", ".hidden", "", "a\\b", "a\x00b", "x\n"],
)
def test_path_refuses_names_that_escape_or_are_not_plain(tmp_path, name):
    with OutputDir(tmp_path / "out") as out:
        with pytest.raises(OutputError, match=r"the output name .* make names from user data") as info:
            out.path(name)
        one_line(info.value)
        with pytest.raises(OutputError):
            out.write(name, "x")
    assert not (tmp_path / "x").exists() and not (tmp_path / "b").exists()


def test_subfolders_and_symlinks_out(tmp_path):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    with OutputDir(tmp_path / "out") as out:
        assert out.write("plots/surface.png", b"png") == tmp_path / "out" / "plots" / "surface.png"
        (tmp_path / "out" / "escape").symlink_to(outside)
        with pytest.raises(OutputError, match=r"leads out of the output folder through a symlink"):
            out.write("escape/x.csv", "x")
        assert out.path(safe_name("../../etc/passwd")) == tmp_path / "out" / "etc_passwd"
    assert list(outside.iterdir()) == []
    assert is_complete(tmp_path / "out")


def test_a_tampered_manifest_cannot_make_it_delete_outside(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / MANIFEST_NAME).write_text(
        json.dumps(
            {
                "format": "dexmanip-output-manifest",
                "version": 1,
                "complete": True,
                "files": {"../victim.txt": None, "/etc/hostname": None, "ok.csv": None},
                "stale": {},
            }
        )
    )
    assert read_manifest(folder).files == ("ok.csv",)
    with OutputDir(folder) as out:
        out.write("new.csv", "x")
    assert victim.read_text() == "precious"


@pytest.mark.parametrize("content", ["{not json", "[1, 2]", json.dumps({"format": "other"}), "[" * 100_000])
def test_an_unreadable_manifest_means_nothing_is_owned(tmp_path, content):
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / MANIFEST_NAME).write_text(content)
    (folder / "a.csv").write_text("user")
    assert read_manifest(folder) is None and not is_complete(folder)
    with pytest.raises(OutputError, match=r"a\.csv: it exists and was not written by dexmanip"):
        with OutputDir(folder) as out:
            out.write("a.csv", "x")


def test_is_complete_checks_the_listed_files(tmp_path):
    folder = tmp_path / "out"
    assert not is_complete(folder)
    run_top_k(folder, 2)
    assert is_complete(folder)
    (folder / "sweep_top02.yaml").unlink()
    assert not is_complete(folder)


def test_output_folder_that_is_a_file_or_an_input(tmp_path):
    afile = tmp_path / "X.yaml"
    afile.write_text("x")
    with pytest.raises(OutputError, match=r"X\.yaml: it is an input of this run"):
        OutputDir(afile, inputs=[afile]).__enter__()
    with pytest.raises(OutputError, match=r"it exists and is not a folder"):
        OutputDir(afile).__enter__()
    with pytest.raises(OutputError, match=r"cannot write /proc/dexmanip_out"):
        OutputDir("/proc/dexmanip_out").__enter__()
    assert afile.read_text() == "x"


def test_writing_outside_a_with_block_is_refused(tmp_path):
    out = OutputDir(tmp_path / "out")
    with pytest.raises(OutputError, match=r"not open; use it in a `with` block"):
        out.write("a.csv", "x")


def test_output_errors_are_package_errors_and_pickle():
    import pickle

    exc = OutputError("out/a.csv", "reason")
    assert isinstance(exc, DexmanipError)
    again = pickle.loads(pickle.dumps(exc))
    assert (again.path, again.reason, str(again)) == ("out/a.csv", "reason", "cannot write out/a.csv: reason")


def test_lock_file_records_the_holder(tmp_path):
    with OutputDir(tmp_path / "out"):
        assert (tmp_path / "out" / LOCK_NAME).read_text().strip() == str(os.getpid())


def test_failures_while_committing_keep_the_previous_file(tmp_path, monkeypatch):

    target = tmp_path / "table.csv"
    target.write_text("previous")

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(OutputError, match=r"table\.csv: no space left on the device") as info:
        atomic_write(target, "new", force=True)
    one_line(info.value)
    assert target.read_text() == "previous" and leftovers(tmp_path) == []


def test_permission_denied_is_one_line(tmp_path, monkeypatch):

    import tempfile

    def denied(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(tempfile, "mkstemp", denied)  # what a read-only folder does (root is never denied)
    with pytest.raises(OutputError, match=r"out\.csv: permission denied$"):
        atomic_write(tmp_path / "out.csv", "x")


def test_a_symlinked_lock_file_is_not_followed(tmp_path):
    precious = tmp_path / "precious.txt"
    precious.write_text("do not truncate")
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / LOCK_NAME).symlink_to(precious)
    with pytest.raises(OutputError, match=r"\.dexmanip\.lock: it is a symlink; remove it"):
        OutputDir(folder).__enter__()
    assert precious.read_text() == "do not truncate"


# ---------------------------------------------------------------------- hostile manifests and special files
def planted_manifest(folder, files, stale=None) -> None:
    """A manifest as a killed or tampered run leaves it (``files`` maps names to records or ``None``)."""
    folder.mkdir(exist_ok=True)
    body = {"format": "dexmanip-output-manifest", "version": 1, "complete": False, "files": files}
    (folder / MANIFEST_NAME).write_text(json.dumps({**body, "stale": stale or {}}))


def record_of(data: bytes) -> dict:
    return {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


@pytest.mark.parametrize("record", [None, {"size": 4}, {"size": 4, "sha256": "not-a-digest"}, "x"])
def test_a_null_or_unknown_record_never_makes_a_file_ours(tmp_path, record):
    folder = tmp_path / "out"
    planted_manifest(folder, {"mine.csv": record, "kept.csv": record})
    (folder / "mine.csv").write_bytes(b"user data\n")
    (folder / "kept.csv").write_bytes(b"more user data\n")
    with pytest.raises(OutputError, match=r"mine\.csv: it exists and was not written by dexmanip") as info:
        with OutputDir(folder) as out:
            out.write("mine.csv", "overwritten")
    one_line(info.value)
    with OutputDir(folder) as out:  # a clean run that writes neither: the previous run's "files" are not removed
        out.write("other.csv", "x")
    assert (folder / "mine.csv").read_bytes() == b"user data\n"
    assert (folder / "kept.csv").read_bytes() == b"more user data\n"
    assert list(manifest(folder)["files"]) == ["other.csv"] and manifest(folder)["stale"] == {}


@pytest.mark.parametrize("record", ["matching", None])
def test_nothing_is_removed_or_written_through_a_symlinked_subfolder(tmp_path, record):
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "file.csv").write_bytes(b"precious")
    folder = tmp_path / "out"
    rec = record_of(b"precious") if record == "matching" else None
    planted_manifest(folder, {"sub/file.csv": rec}, stale={"sub/other.csv": rec})
    (folder / "sub").symlink_to(outside, target_is_directory=True)
    with OutputDir(folder) as out:
        with pytest.raises(OutputError, match=r"sub/file\.csv: the path leads out of the output folder") as info:
            out.write("sub/file.csv", "x")
        one_line(info.value)
        out.write("new.csv", "x")
    assert (outside / "file.csv").read_bytes() == b"precious" and sorted(os.listdir(outside)) == ["file.csv"]
    assert not is_complete(folder) or list(manifest(folder)["files"]) == ["new.csv"]


def special_files(tmp_path) -> list[tuple[str, object]]:
    """(kind, path) of a FIFO, a symlink to a regular file, and (as root) a character device like /dev/null."""
    made = []
    os.mkfifo(tmp_path / "fifo")
    made.append(("FIFO", tmp_path / "fifo"))
    (tmp_path / "target.txt").write_text("pointed to")
    (tmp_path / "link").symlink_to(tmp_path / "target.txt")
    made.append(("symlink", tmp_path / "link"))
    if IS_ROOT:
        import stat

        os.mknod(tmp_path / "null", stat.S_IFCHR | 0o666, os.makedev(1, 3))
        made.append(("device", tmp_path / "null"))
    return made


def test_only_regular_files_are_replaced_even_with_force(tmp_path):
    for kind, path in special_files(tmp_path):
        before = os.lstat(path)
        for force in (False, True):
            with pytest.raises(OutputError, match=rf"it is a {kind}.*replaces only regular files") as info:
                atomic_write(path, "data", force=force)
            one_line(info.value)
        after = os.lstat(path)
        assert (after.st_mode, after.st_ino, after.st_rdev) == (before.st_mode, before.st_ino, before.st_rdev)
    assert (tmp_path / "target.txt").read_text() == "pointed to" and leftovers(tmp_path) == []


def test_output_dir_with_force_replaces_no_special_file(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    os.mkfifo(folder / "table.csv")
    planted_manifest(folder, {"table.csv": None})
    with OutputDir(folder, force=True) as out:
        with pytest.raises(OutputError, match=r"table\.csv: it is a FIFO"):
            out.write("table.csv", "x")
    assert os.path.exists(folder / "table.csv") and not os.path.isfile(folder / "table.csv")


def test_cli_output_force_does_not_replace_a_special_file(tmp_path):
    from click.testing import CliRunner
    from conftest import S1_FILE

    from dexmanip.cli import cli

    for kind, path in special_files(tmp_path):
        before = os.lstat(path)
        res = CliRunner().invoke(cli, ["analyze", str(S1_FILE), "--format", "json", "-o", str(path), "--force"])
        assert res.exit_code == 2, res.output
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and str(path) in lines[0] and kind in lines[0], res.stderr
        assert os.lstat(path).st_ino == before.st_ino
    assert (tmp_path / "target.txt").read_text() == "pointed to"


# ---------------------------------------------------------------------- a full disk, a file-size limit
class FullDisk:
    """A file object that takes ``room`` bytes, then fails as a full disk does (``OSError(ENOSPC)``)."""

    def __init__(self, file, room: int) -> None:
        self._file, self._room = file, room

    def write(self, data) -> int:
        if len(data) > self._room:
            raise OSError(errno.ENOSPC, "No space left on device")
        self._room -= len(data)
        return self._file.write(data)

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._file, name)


def snapshot(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file() and p.name != LOCK_NAME}


@pytest.mark.parametrize("table", ["parquet", "csv"])
def test_a_full_disk_during_a_sweep_table_is_one_line_and_keeps_the_old_outputs(tmp_path, monkeypatch, table):
    from conftest import small_sweep

    import dexmanip

    sweep_file = small_sweep(tmp_path)
    folder = tmp_path / "out"
    dexmanip.sweep(sweep_file, out_dir=folder, table_format=table)
    before = snapshot(folder)
    real_fdopen = os.fdopen

    def fdopen(fd, *args, **kwargs):
        file = real_fdopen(fd, *args, **kwargs)
        return FullDisk(file, 1000) if "candidates" in os.readlink(f"/proc/self/fd/{fd}") else file

    monkeypatch.setattr(os, "fdopen", fdopen)
    with pytest.raises(OutputError, match=rf"out/candidates\.{table}: no space left on the device") as info:
        dexmanip.sweep(sweep_file, out_dir=folder, table_format=table)
    one_line(info.value)
    monkeypatch.undo()
    after = snapshot(folder)
    assert {k: v for k, v in after.items() if k != MANIFEST_NAME} == {
        k: v for k, v in before.items() if k != MANIFEST_NAME
    }
    assert leftovers(folder) == [] and not is_complete(folder)
    dexmanip.sweep(sweep_file, out_dir=folder, table_format=table)  # the next run owns the old files still
    assert is_complete(folder)


def run_limited(args: list[str], limit: int, cwd) -> subprocess.CompletedProcess:
    """The CLI in a child process whose files may not grow past ``limit`` bytes (``EFBIG``, not SIGXFSZ)."""
    import resource
    import signal

    def limit_file_size() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    env = {**os.environ, "PYTHONPATH": SRC}
    code = "import sys; from dexmanip.cli import main; sys.argv[0] = 'dexmanip'; main()"
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=cwd,
        env=env,
        preexec_fn=limit_file_size,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs RLIMIT_FSIZE in a child process")
def test_a_file_size_limit_is_one_line_naming_the_file_for_tables_and_grasp_files(tmp_path):
    from conftest import S1_FILE, small_sweep

    import dexmanip

    sweep_file = small_sweep(tmp_path)
    dexmanip.sweep(sweep_file, out_dir=tmp_path / "out")
    before = snapshot(tmp_path / "out")
    assert len(before["candidates.parquet"]) > 3000
    for table in ("parquet", "csv"):
        res = run_limited(
            ["sweep", str(sweep_file), "--out-dir", "out", "--table", table, "--no-progress"], 3000, tmp_path
        )
        assert res.returncode == 2, res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and f"out/candidates.{table}: the file is too large" in lines[0], res.stderr
        after = snapshot(tmp_path / "out")
        assert {k: v for k, v in after.items() if k != MANIFEST_NAME} == {
            k: v for k, v in before.items() if k != MANIFEST_NAME
        }
        assert leftovers(tmp_path / "out") == []
    grasp = tmp_path / "grasp.json"
    grasp.write_text("the user's previous output\n")
    res = run_limited(["analyze", str(S1_FILE), "--format", "json", "-o", str(grasp), "--force"], 100, tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "grasp.json: the file is too large" in res.stderr
    assert grasp.read_text() == "the user's previous output\n" and leftovers(tmp_path) == []


def test_owns_and_remove_follow_the_records(tmp_path):
    folder = tmp_path / "out"
    run_top_k(folder, 1)
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (outside / "x.csv").write_text("theirs")
    (folder / "sub").symlink_to(outside, target_is_directory=True)
    (folder / "user.csv").write_text("the user's")
    body = manifest(folder)
    body["files"].update({"user.csv": None, "sub/x.csv": record_of(b"theirs")})
    (folder / MANIFEST_NAME).write_text(json.dumps(body))
    with OutputDir(folder) as out:
        assert out.owns("sweep_top01.yaml") and not out.owns("user.csv") and not out.owns("sub/x.csv")
        assert not out.remove("user.csv") and not out.remove("sub/x.csv")
        assert out.remove("sweep_top01.yaml") and not (folder / "sweep_top01.yaml").exists()
    with OutputDir(folder, force=True) as out:
        assert not out.remove("sub/x.csv")  # force never reaches out of the folder
    assert (folder / "user.csv").read_text() == "the user's" and (outside / "x.csv").read_text() == "theirs"
