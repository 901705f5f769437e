"""The README's Python blocks run as a reader would paste them, from the
repository's root, and say what their comments say."""

import contextlib
import io
import os
import re

from conftest import ROOT


def python_blocks():
    text = (ROOT / "README.md").read_text()
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_the_readmes_python_tour_runs_and_its_comments_hold():
    blocks = python_blocks()
    assert blocks, "README.md has no ```python block"
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        for block in blocks:
            names = {}
            with contextlib.redirect_stdout(io.StringIO()) as out:
                exec(compile(block, "README.md", "exec"), names)
            assert out.getvalue()
    finally:
        os.chdir(here)
    # The tour's comments.
    assert names["mask"].tolist() == [True, False]
    assert names["pixels"].shape == (2, 2) and names["rays"].shape == (2, 3)
    assert names["run"].status == "converged"
    assert names["image"].dtype.name == "uint8"
    assert sorted(t["id"] for t in names["tags"]) == list(range(9))
    assert names["row"]["status"] == "ok" and len(names["row"]["velocity"]) == 6
    assert len(names["frame"]) == names["run"].summary["iterations"]
