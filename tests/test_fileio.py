"""Nothing of the user's is ever deleted or damaged (platvib.fileio), names are text
(platvib.textsafe): a full disk, an error or Ctrl-C mid-write leaves the old file and no
temporary; a planted symlink is never followed; what is said written is what is written."""

from __future__ import annotations

import errno
import json
import os

import numpy as np
import pytest

from platvib.cli import main
from platvib.errors import PlatvibError
from platvib.fileio import WriteError, atomic_write
from platvib.textsafe import html_text, script_json, terminal


def _only(directory) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def _full_disk_after(monkeypatch, nbytes: int) -> None:
    """Every file opened from here on takes ``nbytes`` and then raises ENOSPC."""
    real_fdopen = os.fdopen

    class Full:
        def __init__(self, fh):
            self._fh, self._left = fh, nbytes

        def write(self, data):
            if len(data) > self._left:
                self._fh.write(data[: self._left])
                self._left = 0
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            self._left -= len(data)
            return self._fh.write(data)

        def __getattr__(self, name):
            return getattr(self._fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return self._fh.__exit__(*exc)

    monkeypatch.setattr(os, "fdopen", lambda *a, **k: Full(real_fdopen(*a, **k)))


def test_a_full_disk_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "data.csv"
    target.write_text("the user's good file\n")
    _full_disk_after(monkeypatch, 10)
    with pytest.raises(WriteError) as err:
        with atomic_write(target, "w", field="--csv") as fh:
            fh.write("x" * 100)
    assert isinstance(err.value, OSError) and isinstance(err.value, PlatvibError)
    assert "data.csv" in str(err.value) and "No space left" in str(err.value)
    assert target.read_text() == "the user's good file\n"
    assert _only(tmp_path) == ["data.csv"]


def test_ctrl_c_mid_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "f.png"
    target.write_bytes(b"old picture")
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(target, "wb") as fh:
            fh.write(b"half a new pic")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"old picture"
    assert _only(tmp_path) == ["f.png"]


def test_a_figure_interrupted_while_written_leaves_the_old_png(tmp_path, monkeypatch):
    from platvib.plot import _base

    target = tmp_path / "fig.png"
    target.write_bytes(b"old picture")
    fig, ax = _base.figure()
    ax.flat[0].plot([0, 1], [0, 1])

    def interrupted(self, fh, *a, **k):  # the encoder is half way through
        fh.write(b"\x89PNG half")
        raise KeyboardInterrupt

    monkeypatch.setattr(type(fig), "savefig", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _base.write_figure(fig, target)
    assert target.read_bytes() == b"old picture"
    assert _only(tmp_path) == ["fig.png"]


def test_a_written_file_has_the_mode_a_plain_open_gives(tmp_path):
    with atomic_write(tmp_path / "a.txt") as fh:
        fh.write("x")
    plain = tmp_path / "b.txt"
    plain.write_text("x")
    assert os.stat(tmp_path / "a.txt").st_mode == os.stat(plain).st_mode


def test_frf_csv_on_a_full_disk_keeps_the_old_csv_and_names_it(tmp_path, monkeypatch, capsys):
    target = tmp_path / "resp.csv"
    assert main(["frf", "--points", "50", "--csv", str(target)]) == 0
    good = target.read_text()
    capsys.readouterr()
    _full_disk_after(monkeypatch, 1000)
    assert main(["frf", "--points", "400", "--csv", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "resp.csv" in err and "No space left" in err, err
    assert target.read_text() == good
    assert _only(tmp_path) == ["resp.csv"]


@pytest.mark.slow
def test_html_report_on_a_full_disk_leaves_no_cut_report(tmp_path, monkeypatch, capsys):
    target = tmp_path / "r.html"
    _full_disk_after(monkeypatch, 5000)
    assert main(["modes", "--html", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "r.html" in err, err
    assert _only(tmp_path) == []


def test_identify_out_never_follows_a_planted_symlink(tmp_path, capsys):
    """``identify -o OUT`` wrote a fixed ``OUT.tmp``: a symlink planted there had its target
    overwritten with the model text."""
    from platvib.apps.identify.data import write_modal_csv
    from platvib.model.spec import load_model
    from tests.test_identify import _measure, _truth

    paper = load_model("paper")
    rng = np.random.default_rng(61)
    data = _measure(paper, _truth(paper, rng), rng.uniform(-2.5, 2.5, size=(8, 6)), 4, 1e-3, rng)
    csv_path = tmp_path / "m.csv"
    write_modal_csv(data, csv_path)
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "updated.toml"
    os.symlink(victim, tmp_path / "updated.toml.tmp")
    assert main(["identify", str(csv_path), "-o", str(out), "--json"]) == 0
    capsys.readouterr()
    assert victim.read_text() == "precious"
    assert load_model(out).links  # the model was written, and reads back
    assert sorted(_only(tmp_path)) == ["m.csv", "updated.toml", "updated.toml.tmp", "victim.txt"]


@pytest.mark.parametrize("name", ["out.NPZ", "F.MAT", "s.Json"])
def test_statespace_writes_the_file_it_names(tmp_path, capsys, name):
    target = tmp_path / name
    assert main(["statespace", "-o", str(target)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {target}" in out
    assert _only(tmp_path) == [name]
    suffix = name.lower().rsplit(".", 1)[1]
    if suffix == "npz":
        with np.load(target) as z:
            assert z["A"].shape[0] == z["A"].shape[1] > 0
    elif suffix == "mat":
        from scipy.io import loadmat

        assert loadmat(target)["A"].shape[0] > 0
    else:
        assert json.loads(target.read_text())["A"]


def test_sweep_refusal_keeps_the_users_own_lock_file(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("not a sweep")
    (out / ".lock").write_text("the user's own file")
    argv = ["sweep", "paper", "--grid", "theta2=-1:1:3", "--fields", "f", "--out", str(out)]
    assert main(argv) == 2
    assert "holds no sweep" in capsys.readouterr().err
    assert (out / ".lock").read_text() == "the user's own file"


# ------------------------------------------------------------------ names are text


def test_terminal_text_shows_escape_sequences_instead_of_running_them():
    name = "arm\x1b]0;pwned\x07\x1b[2J\r\u202e"
    shown = terminal(name, lines=False)
    assert not any(ord(c) < 32 or 0x7F <= ord(c) <= 0x9F for c in shown)
    assert "\u202e" not in shown and "\\x1b]0;pwned" in shown
    assert terminal("two\nlines") == "two\nlines"


def test_json_in_a_script_element_cannot_end_or_comment_it():
    doc = {"model": "<!--<script></script>&\u2028"}
    text = script_json(doc)
    assert "<" not in text and ">" not in text and "&" not in text and "\u2028" not in text
    assert json.loads(text) == doc
    assert html_text("<b>&'\"") == "&lt;b&gt;&amp;&#x27;&quot;"


def _hostile_model(tmp_path, name: str):
    from platvib.model.spec import resolve_model_path

    text = resolve_model_path("paper").read_text()
    head, tail = text.split('name = "paper"', 1)
    path = tmp_path / "hostile.toml"
    path.write_text(f"{head}name = {json.dumps(name)}{tail}")
    return path


@pytest.mark.slow
def test_a_model_named_like_markup_keeps_the_reports_summary_parseable(tmp_path, capsys):
    import re

    path = _hostile_model(tmp_path, "<!--<script>")
    page = tmp_path / "r.html"
    assert main(["modes", str(path), "--html", str(page)]) == 0
    capsys.readouterr()
    text = page.read_text()
    blocks = re.findall(r'<script type="application/json" id="([^"]+)">(.*?)</script>', text, re.S)
    assert blocks
    for _, body in blocks:
        json.loads(body)
    assert "<!--<script>" not in text


def test_csv_headers_and_configuration_names_are_never_echoed_raw(tmp_path, capsys):
    from platvib.model.spec import resolve_model_path

    csv_path = tmp_path / "e.csv"
    csv_path.write_text("t,f\x1b]0;TITLE\x07\x1b[2J,y\n0,1,2\n0.1,1,2\n")
    assert main(["estimate", str(csv_path)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\x07" not in err and "\\x1b[2J" in err, err
    text = resolve_model_path("paper").read_text()
    model = tmp_path / "cfg.toml"
    model.write_text(text.replace("\nwrist_turned =", '\n"w\\u001b[2J\\r" ='))
    assert main(["modes", str(model), "--config", "x\x1b[2J"]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\r" not in err and "w\\x1b[2J\\x0d" in err, err
    assert main(["modes", str(model), "--config", "w\x1b[2J\r"]) == 0
    out, err = capsys.readouterr()
    assert "\x1b" not in out + err and "\r" not in out + err


def test_a_rewritten_file_keeps_its_permissions(tmp_path):
    target = tmp_path / "private.csv"
    target.write_text("old")
    os.chmod(target, 0o600)
    with atomic_write(target) as fh:
        fh.write("new")
    assert target.read_text() == "new" and os.stat(target).st_mode & 0o777 == 0o600
