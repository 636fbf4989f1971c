"""Progress: tqdm when installed, else a plain line; silent when disabled."""

import io
import sys

from trimopt.study.progress import Progress


def test_plain_line_without_tqdm(monkeypatch):
    monkeypatch.setitem(sys.modules, "tqdm", None)  # import tqdm -> ImportError
    out = io.StringIO()
    bar = Progress(4, initial=1, stream=out, desc="s")
    for ok in (True, False, True):
        bar.update({"success": ok})
    bar.write("a point line")
    bar.close()
    text = out.getvalue()
    assert "s: 4/4 points, 1 failed" in text and "a point line" in text


def test_disabled_is_silent():
    out = io.StringIO()
    bar = Progress(3, stream=out, enabled=False)
    bar.update({"success": True})
    bar.close()
    assert out.getvalue() == "" and bar.n == 1
