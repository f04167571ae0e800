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
    """Rule: .ci/run's line after "# README test command:" is the README's test command."""
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    ci_command = lines[lines.index("# README test command:") + 1]
    assert ci_command == _readme_command("<!-- test-command -->")


#: The README is a user guide a newcomer reads in minutes; the method and the results live
#: in docs/ and the generated summaries it links to.
README_MAX_CHARACTERS = 12_000


def test_the_readme_is_a_short_user_guide():
    """Rule: README.md holds at most 12,000 characters."""
    n = len((ROOT / "README.md").read_text(encoding="utf-8"))
    assert n <= README_MAX_CHARACTERS, f"README.md has {n} characters"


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


def _layers() -> list[str]:
    import tomllib

    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"][
        "contracts"]
    (layers,) = [c["layers"] for c in contracts if c["type"] == "layers"]
    return [m.strip(" ()") for line in layers for m in line.replace(":", "|").split("|")]


def test_every_top_level_module_has_a_layer():
    """Rule: each package and module directly under optdesign/ is in the layers contract."""
    pkg = ROOT / "optdesign"
    names = {p.stem if p.is_file() else p.name for p in pkg.iterdir()
             if (p.suffix == ".py" and p.stem not in ("__init__", "__main__"))
             or (p.is_dir() and (p / "__init__.py").exists())}
    missing = sorted(f"optdesign.{n}" for n in names if f"optdesign.{n}" not in _layers())
    assert not missing, f"add {missing} to [tool.importlinter] layers in pyproject.toml"


def test_readme_layout_lists_every_top_level_module():
    """Rule: the README's Layout section names every package and module under optdesign/."""
    text = (ROOT / "README.md").read_text().split("## Layout", 1)[1]
    pkg = ROOT / "optdesign"
    missing = [p.name for p in pkg.iterdir()
               if p.is_dir() and (p / "__init__.py").exists()
               and f"`optdesign/{p.name}/`" not in text]
    assert not missing, f"README Layout has no row for {missing}"


def test_workers_must_be_a_positive_integer():
    """Rule: `--workers 0` is refused by the parser (exit 2) with the range and what was found."""
    r = subprocess.run([sys.executable, "-m", "optdesign", "run", "filippeschi2021_paper",
                        "--workers", "0"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert "--workers: expected an integer in [1, 256], got 0" in r.stderr
