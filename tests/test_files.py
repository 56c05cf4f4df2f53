"""The atomic-write helper ``wdpr_hil.files``: all or nothing, and no temporary file left."""

import os
import stat

import pytest

from wdpr_hil import files


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_write_bytes_and_text_create_and_replace(tmp_path):
    target = tmp_path / "out.bin"
    assert files.atomic_write_bytes(target, b"\x00first") == target
    assert target.read_bytes() == b"\x00first"
    files.atomic_write_bytes(target, b"second")
    assert target.read_bytes() == b"second"
    page = tmp_path / "index.html"
    files.atomic_write_text(page, "caf\u00e9\nline 2\r\n")
    assert page.read_bytes() == "caf\u00e9\nline 2\r\n".encode("utf-8")  # newlines as given
    assert _names(tmp_path) == ["index.html", "out.bin"]


def test_writer_yields_the_temporary_file_beside_the_target(tmp_path):
    target = tmp_path / "gains.yaml"
    target.write_text("old\n")
    with files.atomic_writer(target, "w") as f:
        f.write("new\n")
        f.flush()
        temp = os.fspath(f.name)
        # the block can read back what it wrote before it is committed
        assert open(temp).read() == "new\n"
        assert os.path.dirname(temp) == os.fspath(tmp_path)
        assert target.read_text() == "old\n"
    assert target.read_text() == "new\n"
    assert not os.path.exists(temp)
    assert _names(tmp_path) == ["gains.yaml"]


@pytest.mark.parametrize("error", [OSError("disk full (simulated)"), KeyboardInterrupt()])
def test_failure_leaves_the_old_file_and_no_temporary_file(tmp_path, error):
    target = tmp_path / "run.mcap"
    target.write_bytes(b"previous run")
    with pytest.raises(type(error)):
        with files.atomic_writer(target) as f:
            f.write(b"half of a new ru")
            raise error
    assert target.read_bytes() == b"previous run"
    assert _names(tmp_path) == ["run.mcap"]


def test_failure_without_an_old_file_leaves_nothing(tmp_path):
    with pytest.raises(ValueError, match="checked"):
        with files.atomic_writer(tmp_path / "new.json", "w") as f:
            f.write("{")
            raise ValueError("checked and refused")
    assert _names(tmp_path) == []


def test_failed_replace_removes_the_temporary_file(tmp_path):
    # the destination is a folder: os.replace fails after the data was written
    (tmp_path / "taken").mkdir()
    with pytest.raises(OSError):
        files.atomic_write_bytes(tmp_path / "taken", b"data")
    assert _names(tmp_path) == ["taken"]
    assert list((tmp_path / "taken").iterdir()) == []


def test_new_files_get_the_usual_permissions(tmp_path):
    # tempfile would make them 0o600; the helper's are those of open(): 0o666 less umask
    umask = os.umask(0o022)
    try:
        files.atomic_write_text(tmp_path / "report.html", "<p>")
    finally:
        os.umask(umask)
    assert stat.S_IMODE((tmp_path / "report.html").stat().st_mode) == 0o644


def test_temporary_names_are_hidden_and_distinct(tmp_path):
    names = {files.temporary_path_for(tmp_path / "a.json").name for _ in range(50)}
    assert len(names) == 50
    assert all(n.startswith(".a.json.") and n.endswith(".tmp") for n in names)


def test_bad_mode_is_refused(tmp_path):
    with pytest.raises(ValueError, match="mode"):
        with files.atomic_writer(tmp_path / "x", "a"):
            pass
    with pytest.raises(ValueError, match="text mode"):
        with files.atomic_writer(tmp_path / "x", "wb", encoding="utf-8"):
            pass
    assert _names(tmp_path) == []
