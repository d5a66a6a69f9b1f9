"""Child processes milrig starts (the compiler, the FMU build): their temporary files go into
the caller's own temporary folder, so they leave with it."""

from __future__ import annotations

import sys

from milrig import _children
from milrig.io import outputs


def test_a_childs_temporary_files_go_into_the_given_folder(tmp_path):
    inner = tmp_path / "own" / "tmp"
    code = ("import tempfile, os; f = tempfile.NamedTemporaryFile(delete=False); "
            "print(tempfile.gettempdir()); print(os.environ['TMPDIR'])")
    res = _children.run([sys.executable, "-c", code], tmpdir=inner)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == [str(inner), str(inner)]
    assert len(list(inner.iterdir())) == 1   # the child's file is there, and nowhere else


def test_a_temporary_folder_is_removed_with_what_children_left_in_it(tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)   # TMPDIR read again
    with outputs.temporary_folder("milrig-test-") as tmp:
        _children.run([sys.executable, "-c", "import tempfile; tempfile.mkstemp()"],
                      tmpdir=tmp / "tmp")
        assert list((tmp / "tmp").iterdir())
    assert list(tmp_path.iterdir()) == []
