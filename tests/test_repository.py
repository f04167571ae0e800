"""Repository rules: CI runs the README's test command; the CLI never shows a traceback."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_command(marker: str) -> str:
    text = (ROOT / "README.md").read_text()
    block = text.split(marker, 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    return block.strip()


def test_ci_runs_exactly_the_readme_test_command():
    """Rule: .ci/run's last line is the README's test command, character for character."""
    ci_last = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci_last == _readme_command("<!-- test-command -->")


def test_cli_bad_input_prints_one_line_and_exits_2(tmp_path):
    """Rule: a malformed robot file gives exit status 2 and a single stderr line, no traceback."""
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nconvention = "sideways"\n')
    r = subprocess.run(
        [sys.executable, "-m", "optdesign", "robots", str(bad)],
        capture_output=True, text=True, cwd=ROOT,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert str(bad) in r.stderr


def test_readme_python_examples_run():
    """Rule: the README's Python API examples run as written (in order, one namespace)."""
    text = (ROOT / "README.md").read_text()
    blocks = [b.split("```", 1)[0] for b in text.split("```python")[1:]]
    assert blocks, "README has no Python example"
    ns: dict = {}
    for b in blocks:
        exec(compile(b, "README.md", "exec"), ns)  # noqa: S102
    assert ns["res"].success.shape == (21, 7)   # six seeds + the restart column
