"""The README's example runs as printed, and the reclaimed energy it prints is physical."""
import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_example_runs(capsys):
    text = README.read_text()
    block = re.search(r"## Example.*?```python\n(.*?)```", text, re.S).group(1)
    exec(compile(block, "README example", "exec"), {})
    out = capsys.readouterr().out
    reclaimed = float(re.search(r"([0-9.]+) J reclaimed", out).group(1))
    assert 2.0 < reclaimed < 7.3  # some, and less than the 7.3 J in the exhaust (eq 14)


def test_readme_starts_with_the_two_commands():
    lines = README.read_text().splitlines()
    block = lines[lines.index("```bash") + 1: lines.index("```bash") + 3]
    assert "pbc-bond table33" in block[0] and "pip install" in block[0]
    assert block[1].startswith("bash .ci/test")
    script = (README.parent / ".ci" / "test").read_text()
    assert "apt-get install" in script and "ngspice" in script and "python3 -m pytest" in script
    assert "bash .ci/test" in (README.parent / ".ci" / "run").read_text()  # CI runs exactly the README's command
