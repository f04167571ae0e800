"""The search stages behind one interface: run, report, registry, records."""

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from conftest import FIXTURE_RESULTS

from optdesign.errors import ConfigError
from optdesign.optimize.executor import InProcessExecutor
from optdesign.results_format import RecordError, read_study_record, write_json
from optdesign.study.config import load_study
from optdesign.study.records import hopping_steps, stage_reports, stages_record
from optdesign.study.run import search_context
from optdesign.study.stages import (
    STAGES,
    SearchArchive,
    Stage,
    StageReport,
    StageWork,
    stage_class,
)
from optdesign.study.stages.lifted import LiftedStage

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "studies" / "filippeschi2021_paper.toml"
PAPER_RESULTS = FIXTURE_RESULTS / "filippeschi2021_paper"
METHODS = 'methods = ["nested", "lifted", "hopping"]'


def _tiny(robot: str = "ur5"):
    """The paper study cut down to two short nested starts and one lifted solve."""
    study = load_study("filippeschi2021_paper")
    return study.with_overrides(
        robots=(robot,),
        multistart=replace(study.multistart, starts=2, max_local_evaluations=20),
        lifted=replace(study.lifted, starts=1, rounds=1, from_starts=2))


def test_stages_run_through_the_one_interface_and_report_M_before_and_after():
    """Rule: a stage runs as ``stage.run(context, archive)`` and reports M before and after.

    The nested stage starts from an empty archive (no M before) and leaves its best
    minimum; the lifted stage, built from its own settings only (no study), starts from
    that M and keeps the best, so its M after is at most its M before. The reports are
    the archive's, in the order the stages ran.
    """
    study = _tiny()
    logged: list[str] = []
    context = search_context(study, "ur5", InProcessExecutor(), progress_enabled=False,
                             log=logged.append)
    archive = SearchArchive()
    nested = STAGES["nested"].from_study(study, "ur5").run(context, archive)
    assert isinstance(nested, StageReport) and nested.name == "nested"
    assert nested.M_before is None and nested.M_after == archive.best.M
    assert nested.solves == len(archive.runs) == 2 and nested.cost_s > 0
    assert archive.wall["nested"] == nested.wall_s and archive.best_stage == "nested"

    lifted = LiftedStage(study.lifted, study.multistart).run(context, archive)
    assert lifted.name == "lifted" and lifted.M_before == nested.M_after
    assert lifted.M_after is not None and lifted.M_after <= lifted.M_before
    assert lifted.M_after == archive.best.M
    assert lifted.solves == sum(len(r["result"].history) for r in archive.lifted)
    assert lifted.details["starts"] == len(archive.lifted) == 1
    assert archive.reports == [nested, lifted]


def test_a_stage_that_finds_nothing_to_start_from_reports_why_and_keeps_the_archive():
    """Rule: the hopping without lifted optima is skipped: same M, no solves, a reason."""
    study = _tiny()
    context = search_context(study, "ur5", InProcessExecutor(), progress_enabled=False,
                             log=lambda line: None)
    archive = SearchArchive()
    report = STAGES["hopping"].from_study(study, "ur5").run(context, archive)
    assert report.M_before is None and report.M_after is None and report.solves == 0
    assert "skipped" in report.details and "hopping" not in archive.wall


def test_any_stage_subclass_is_reported_by_the_one_interface():
    """Rule: :meth:`Stage.run` reports what :meth:`Stage.search` leaves in the archive."""

    class Evaluation:  # the one field the archive reads
        def __init__(self, M):
            self.M = M

    class Halve(Stage):
        name = "halve"

        def search(self, context, archive):
            archive.take(self.name, Evaluation(archive.best.M / 2))
            return StageWork(solves=3, cost_s=1.5, details={"factor": 0.5})

    archive = SearchArchive(best=Evaluation(4e-4), best_stage="nested")
    report = Halve().run(None, archive)
    assert (report.name, report.M_before, report.M_after) == ("halve", 4e-4, 2e-4)
    assert (report.solves, report.cost_s, report.details) == (3, 1.5, {"factor": 0.5})
    assert archive.best_stage == "halve" and archive.reports == [report]


@pytest.mark.parametrize("robot", ["ur5", "ur5p1", "panda"])
def test_every_stage_is_built_by_the_one_from_study_with_only_its_declared_tables(robot):
    """Rule: a registered stage declares its study tables; the base builds it from them.

    No stage defines its own constructor or ``from_study``; the stage the base's
    ``from_study`` builds holds exactly its declared tables, each the study's own object
    for the robot (``hopping``: the robot's ``[hopping.<robot>]`` settings where it has that
    sub-table, as the Panda has in the paper study, else ``[hopping]``'s), and nothing else
    of the study.
    """
    study = load_study("filippeschi2021_paper")
    assert (study.hopping_for(robot) != study.hopping) == (robot == "panda")

    def table(name):
        return study.hopping_for(robot) if name == "hopping" else getattr(study, name)

    for name, cls in STAGES.items():
        assert "__init__" not in vars(cls) and "from_study" not in vars(cls)
        assert cls.from_study.__func__ is Stage.from_study.__func__
        assert cls.tables and all(t in study.__dataclass_fields__ for t in cls.tables)
        stage = cls.from_study(study, robot)
        assert set(vars(stage)) == set(cls.tables), name
        assert all(getattr(stage, t) is table(t) for t in cls.tables), name
    assert STAGES["hopping"].tables == ("hopping", "descent", "lifted", "multistart")
    assert STAGES["exact"].tables == ("exact", "multistart")


def test_the_one_constructor_takes_exactly_the_declared_tables():
    """Rule: a stage takes its declared tables, by position or name; anything else is refused."""
    study = load_study("filippeschi2021_paper")
    by_name = LiftedStage(multistart=study.multistart, lifted=study.lifted)
    assert (by_name.lifted, by_name.multistart) == (study.lifted, study.multistart)
    for args, kw in [((study.lifted,), {}), ((study.lifted, study.multistart, None), {}),
                     ((study.lifted,), {"lifted": study.lifted, "multistart": None}),
                     ((study.lifted, study.multistart), {"exact": study.exact})]:
        with pytest.raises(TypeError):
            LiftedStage(*args, **kw)
    with pytest.raises(TypeError):
        type("Bad", (Stage,), {"name": "bad", "tables": ("run",)})


@pytest.mark.parametrize("methods", [
    '["nested", "annealing"]',
    '["nested", "lifted", "exchange"]',
    '["lifted", "nested"]',
    '["nested", "hopping", "lifted"]',
    '["nested", "lifted", "lifted"]',
    '"nested"',
])
def test_an_unknown_or_misplaced_stage_is_a_config_error_naming_file_and_key(tmp_path, methods):
    """Rule: the registry refuses a stage name it does not have, or a list out of order."""
    p = tmp_path / "bad.toml"
    p.write_text(PAPER.read_text().replace(METHODS, f"methods = {methods}"))
    with pytest.raises(ConfigError) as err:
        load_study(p)
    assert err.value.key == "methods" and str(p) in str(err.value)


def test_the_registry_names_every_stage_and_refuses_others():
    """Rule: each stage of the registry is found by its name; another name is a ConfigError."""
    assert list(STAGES) == ["nested", "lifted", "hopping", "exact"]
    assert all(stage_class(n, "s.toml").name == n for n in STAGES)
    for name in ("annealing", "exchange"):
        with pytest.raises(ConfigError) as err:
            stage_class(name, "s.toml")
        assert (err.value.path, err.value.key) == ("s.toml", "methods")
        assert f"'{name}'" in str(err.value) and "nested" in err.value.expected


def test_exchange_in_methods_or_an_exchange_table_is_refused_like_any_unknown_one(tmp_path):
    """Rule: ``exchange`` in ``methods`` or an ``exchange`` table is a ConfigError.

    The stage is not registered and the table is not a key of a study file, so both get the
    package's error naming the file and the key, as any other unknown stage or table does.
    """
    p = tmp_path / "bad.toml"
    p.write_text(PAPER.read_text().replace(METHODS, 'methods = ["nested", "lifted", "exchange"]'))
    with pytest.raises(ConfigError) as err:
        load_study(p)
    assert err.value.key == "methods" and str(p) in str(err.value)
    assert "'exchange'" in str(err.value)
    p.write_text("exchange = { elites = 2 }\n" + PAPER.read_text())  # a top-level table
    with pytest.raises(ConfigError) as err:
        load_study(p)
    assert err.value.key == "exchange" and str(p) in str(err.value)


def test_an_unknown_stage_on_the_cli_is_one_line_exit_2(tmp_path):
    """Rule: `optdesign run` on a study with an unknown stage prints one line and exits 2."""
    p = tmp_path / "bad.toml"
    p.write_text(PAPER.read_text().replace(METHODS, 'methods = ["nested", "annealing"]'))
    r = subprocess.run([sys.executable, "-m", "optdesign", "run", str(p)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    line, = r.stderr.strip().splitlines()
    assert str(p) in line and "'methods'" in line and "annealing" in line


def _reports() -> list[StageReport]:
    steps = [{"name": "coarse", "M_before": 1.6e-4, "M_after": 1.35e-4, "solves": 306,
              "cost_s": 383.6},
             {"name": "settle", "M_before": 1.35e-4, "M_after": 1.268e-4, "solves": 1,
              "cost_s": 0.08}]
    return [StageReport("nested", None, 2.1e-4, 64, 120.5, 61.0,
                        {"starts": 64, "distinct_minima": 40}),
            StageReport("lifted", 2.1e-4, 1.6e-4, 9, 30.25, 16.0, {"starts": 3}),
            StageReport("hopping", 1.6e-4, 1.268e-4, 307, 383.68, 200.0, {"steps": steps}),
            StageReport("exact", 1.268e-4, 1.268e-4, 400, None, 55.0, {"all_free": True})]


def test_the_stage_reports_round_trip_through_the_record_writer_and_reader(tmp_path):
    """Rule: a record's ``stages`` list reads back as the reports it was written from."""
    rec = json.loads((PAPER_RESULTS / "ur5.json").read_text())
    rec["stages"] = stages_record(_reports())
    path = tmp_path / "ur5.json"
    write_json(path, rec)
    back = read_study_record(path)
    assert stage_reports(back) == _reports()
    # the hopping's steps come from its report, not from the hopping record's fields
    assert hopping_steps(back) == _reports()[2].details["steps"]


def test_a_malformed_stage_report_names_the_file_and_the_key(tmp_path):
    """Rule: the record reader checks ``stages``: a wrong entry names file and key."""
    rec = json.loads((PAPER_RESULTS / "ur5.json").read_text())
    rec["stages"] = stages_record(_reports())
    rec["stages"][1]["M_before"] = "low"
    path = tmp_path / "ur5.json"
    write_json(path, rec)
    with pytest.raises(RecordError) as err:
        read_study_record(path)
    assert "stages[1].M_before" in str(err.value) and str(path) in str(err.value)


def test_a_record_without_stage_reports_gives_the_steps_of_its_hopping_fields():
    """Rule: a stored record written without ``stages`` still yields the hopping's steps.

    From its ``best_M_before_*`` fields: the coarse step ends at M before the descent,
    the settling starts at M before the settling and ends at the hopping's best; and bench
    robustness reads the same M before and after from both forms of the record.
    """
    from optdesign.bench.robustness import stage_numbers

    old = read_study_record(PAPER_RESULTS / "ur5.json")
    assert stage_reports(old) is None
    h = old["hopping"]
    steps = {s["name"]: s for s in hopping_steps(old)}
    assert steps["coarse"]["M_after"] == h["best_M_before_descent"]
    assert steps["descent"]["M_before"] == h["best_M_before_descent"]
    assert steps["settle"]["M_before"] == h["best_M_before_settle"]
    assert steps["settle"]["M_after"] == h["best_M"] == old["M"]
    names = list(steps)
    assert all(steps[b]["M_before"] == steps[a]["M_after"] for a, b in zip(names, names[1:]))
    first = stage_numbers(old)
    new = dict(old)
    new["stages"] = stages_record([
        StageReport("nested", None, old["nested"]["best_M"], 64, 1.0, 1.0),
        StageReport("lifted", old["nested"]["best_M"], first["M_before_hopping"], 3, 1.0, 1.0),
        StageReport("hopping", first["M_before_hopping"], old["M"], 1, 1.0, 1.0,
                    {"steps": list(steps.values())})])
    second = stage_numbers(new)
    assert {k: v for k, v in first.items() if k.startswith("M_")} == \
        {k: v for k, v in second.items() if k.startswith("M_")}
    assert math.isclose(first["settle_cost"], second["settle_cost"])


def test_a_record_with_fine_stage_solves_counts_them_in_the_coarse_step():
    """Rule: a stored hopping's solves before the descent are its coarse step, whatever tag.

    The coarse step ends at ``best_M_before_descent``, then the descent and the settling.
    Its ``best_M_before_polish``, ``polish_generations_run`` and ``polish_stopped`` are
    ignored; the solves tagged ``polish`` are part of the coarse step's solves and cost.
    """
    old = read_study_record(PAPER_RESULTS / "ur5.json")
    h = old["hopping"]
    plain = {s["name"]: s for s in hopping_steps(old)}
    h["solves"].append({**next(s for s in h["solves"] if s["origin"][0] == "hop"),
                        "origin": ["polish", 0, 0], "wall_time": 2.5})
    h.update(polish_generations_run=1, polish_stopped="patience",
             best_M_before_polish=h["best_M_before_descent"] * 1.5)
    steps = {s["name"]: s for s in hopping_steps(old)}
    assert list(steps) == list(plain) and "fine" not in steps
    assert steps["coarse"]["solves"] == plain["coarse"]["solves"] + 1
    assert math.isclose(steps["coarse"]["cost_s"], plain["coarse"]["cost_s"] + 2.5)
    assert steps["coarse"]["M_after"] == h["best_M_before_descent"]


def test_a_results_folders_study_loads_without_its_fine_stage_keys(tmp_path):
    """Rule: a results folder's study loads with ``recorded=True``, without its polish keys.

    ``load_study(..., recorded=True)`` drops ``[hopping]``'s ``polish_*`` keys (and those of
    its robot sub-tables); a study file with them is refused with ConfigError naming the
    file and the key.
    """
    stored = FIXTURE_RESULTS / "filippeschi2021" / "study.toml"
    assert "polish_steps" in stored.read_text()
    with pytest.raises(ConfigError) as err:
        load_study(stored)
    assert err.value.key.startswith("hopping.polish_") and str(stored) in str(err.value)
    study = load_study(stored, recorded=True)
    shipped = load_study("filippeschi2021")
    assert all(study.hopping_for(r) == shipped.hopping_for(r) for r in shipped.robots)
    assert study.descent == shipped.descent
    p = tmp_path / "sub.toml"
    p.write_text((ROOT / "studies" / "filippeschi2021_paper.toml").read_text()
                 + "\n[hopping.ur5]\npolish_steps = []\n")
    with pytest.raises(ConfigError) as err:
        load_study(p)
    assert err.value.key == "hopping.ur5.polish_steps" and str(p) in str(err.value)
    assert load_study(p, recorded=True).hopping_for("ur5") == load_study(
        "filippeschi2021_paper").hopping_for("ur5")
