"""docs/composing.md runs as printed: every ```python block, in order, in one namespace."""
import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "composing.md"


def test_composing_guide_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) >= 6
    monkeypatch.chdir(tmp_path)  # the guide writes winch.csv, winch.png, winch.fmu here
    namespace: dict = {}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/composing.md block {k + 1}", "exec"), namespace)
    out = capsys.readouterr().out
    assert "closure" in out and "b_bearing = " in out
    for section in ("buck: mean output", "after 1 s: A", "from two end values", "drum speed at 6, 12, 24 V",
                    "electrical twin"):
        assert section in out, section
    assert (tmp_path / "winch.csv").read_text().splitlines()[1].startswith("t [s],motor.L_a.i [A]")
    for name in ("winch.png", "winch_graph.png", "winch.fmu"):
        assert (tmp_path / name).stat().st_size > 0, name
