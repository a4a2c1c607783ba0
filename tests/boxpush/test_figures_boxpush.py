"""deploy/_figures_boxpush.py honours the `swarm figures` interface: exactly figN.png and figN.md,
the .md marked quick, naming its command and a `paper` column."""

import pytest

from deploy._figures_boxpush import make_fig21, make_fig23


@pytest.mark.parametrize("make, n", [(make_fig21, 21), (make_fig23, 23)])
def test_quick_figure_writes_png_and_md(tmp_path, make, n):
    said = []
    make(tmp_path, quick=True, workers=1, progress=said.append)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"fig{n}.md", f"fig{n}.png"]
    md = (tmp_path / f"fig{n}.md").read_text()
    assert md.startswith("**quick**") and f"`swarm figures {n} --quick`" in md and "| paper |" in md
    assert (tmp_path / f"fig{n}.png").stat().st_size > 20000 and said
