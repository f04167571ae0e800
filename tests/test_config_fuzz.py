"""Property-based tests of the data files: any mutation gives a clear error."""

from __future__ import annotations

import tomllib

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from optdesign.cli import main
from optdesign.config import REPO_ROOT

#: The files mutated: the default study and the smoke sweep.
STUDY = tomllib.loads((REPO_ROOT / "studies" / "filippeschi2021_paper.toml").read_text())
SWEEP = tomllib.loads((REPO_ROOT / "studies" / "sweeps" / "smoke.toml").read_text())

VALUES = st.one_of(
    st.booleans(), st.integers(-10**6, 10**6),
    st.floats(allow_nan=False, allow_infinity=False, width=32), st.text(max_size=6),
    st.lists(st.one_of(st.integers(-5, 5), st.floats(-2, 2), st.text(max_size=3)),
             max_size=4),
    st.dictionaries(st.text(min_size=1, max_size=4), st.integers(-3, 3), max_size=2))


def _leaves(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict) and v:
            yield from _leaves(v, (*prefix, k))
        if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):  # arrays of tables ([[axes]]): into each entry
                yield from _leaves(x, (*prefix, k, i))
        yield (*prefix, k)


def _mutated(data: dict, path: tuple, action: str, value):
    import copy

    out = copy.deepcopy(data)
    node = out
    for k in path[:-1]:
        node = node[k]
    if action == "delete":
        node.pop(path[-1], None)
    elif action == "unknown":
        node[f"{path[-1]}_x"] = value
    else:
        node[path[-1]] = value
    return out


def _dry_run(tmp_path, sweep: dict, study: dict | None, capsys) -> None:
    if study is not None:
        (tmp_path / "base.toml").write_text(tomli_w.dumps(study))
        sweep = dict(sweep, base=str(tmp_path / "base.toml"))
    (tmp_path / "sweep.toml").write_text(tomli_w.dumps(sweep))
    code = main(["sweep", str(tmp_path / "sweep.toml"), "--dry-run"])
    err = capsys.readouterr().err
    assert code in (0, 2), code
    assert "Traceback" not in err
    if code == 2:
        assert err.startswith("optdesign sweep: error:") and err.count("\n") == 1


FUZZ = settings(max_examples=120, deadline=None, derandomize=True,  # repeatable in CI
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@FUZZ
@given(path=st.sampled_from(sorted(_leaves(STUDY))),
       action=st.sampled_from(["replace", "delete", "unknown"]), value=VALUES)
def test_mutated_study_files_give_only_the_package_error(tmp_path, capsys, path, action,
                                                         value):
    """Mutated study files give only the package error.

    Rule: any value replaced, key deleted or unknown key added in the base study
    gives either a valid sweep or the package's one-line validation error (exit code 2),
    never a traceback.
    """
    _dry_run(tmp_path, SWEEP, _mutated(STUDY, path, action, value), capsys)


@FUZZ
@given(path=st.sampled_from(sorted(_leaves(SWEEP))),
       action=st.sampled_from(["replace", "delete", "unknown"]), value=VALUES)
def test_mutated_sweep_files_give_only_the_package_error(tmp_path, capsys, path, action,
                                                         value):
    """Mutated sweep files give only the package error.

    Rule: the same for the sweep file itself.
    """
    _dry_run(tmp_path, _mutated(SWEEP, path, action, value), None, capsys)


@pytest.mark.parametrize("name", ["smoke", "kappa", "patient_size", "axial_force"])
def test_shipped_sweeps_validate(name, capsys):
    """Shipped sweeps validate.

    Rule: every shipped sweep file passes its own dry run.
    """
    assert main(["sweep", name, "--dry-run"]) == 0
