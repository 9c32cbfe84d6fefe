"""`impedtool check`: the negative corpus must fail with exactly the expected lines; formats,
exit codes, rule selection, suppression, configuration."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from impedtool.check.rules import RULES
from impedtool.cli import app
from tests.support import CORPUS, ROOT, SPECS


@pytest.fixture
def in_root(monkeypatch):
    monkeypatch.chdir(ROOT)
    monkeypatch.delenv("GITHUB_ACTIONS", raising=False)


def run(*args: str, env: dict[str, str] | None = None):
    return CliRunner().invoke(app, ["check", *map(str, args)], env=env)


def test_negative_corpus_fails_with_exactly_the_expected_lines(in_root):
    result = run("tests/corpus")
    assert result.exit_code == 1
    assert result.stdout == (CORPUS / "expected.txt").read_text()


def test_shipped_specs_pass(in_root):
    result = run("specs")
    assert result.exit_code == 0, result.stdout
    assert "1 suppressed" in result.stdout  # experiment 4's chamfer jam, with its reason


def test_unreadable_file_exits_2_and_other_files_are_still_checked(in_root, tmp_path):
    (tmp_path / "broken.yaml").write_text("name: [unclosed\n")
    (tmp_path / "bad.yml").write_text((CORPUS / "force_limit.yaml").read_text())
    result = run(tmp_path)
    assert result.exit_code == 2
    assert "yaml-syntax" in result.stdout
    assert "force-limit" in result.stdout
    missing = run(tmp_path / "nope")
    assert missing.exit_code == 2
    assert "unreadable" in missing.stdout


def test_strict_makes_warnings_fail(in_root):
    assert run(CORPUS / "units.yaml").exit_code == 0
    assert run(CORPUS / "units.yaml", "--strict").exit_code == 1


def test_select_and_ignore(in_root):
    only = run("tests/corpus", "--select", "force-limit")
    assert {line.split()[2] for line in only.stdout.splitlines()[:-1]} == {"force-limit"}
    without = run("tests/corpus", "--ignore", "force-limit,stability")
    rules = {line.split()[2] for line in without.stdout.splitlines()[:-1]}
    assert "force-limit" not in rules
    assert "stability" not in rules
    assert "chamfer-jam" in rules
    bad = run("tests/corpus", "--select", "no-such-rule")
    assert bad.exit_code == 2
    assert "unknown rule" in bad.stderr


def test_json_format(in_root):
    result = run("tests/corpus", "--format", "json")
    report = json.loads(result.stdout)
    assert report["pass"] is False
    assert report["command"] == "check"
    rules = {p["rule"] for p in report["problems"]}
    assert {"force-limit", "chamfer-jam", "stability", "schema"} <= rules
    suppressed = [p for p in report["problems"] if p["suppressed"]]
    assert suppressed[0]["suppressed"] == "the fixture limits travel to 5 mm in practice"


def test_github_format_is_auto_detected(in_root):
    env = {**os.environ, "GITHUB_ACTIONS": "true"}
    result = run("tests/corpus/force_limit.yaml", env=env)
    first = result.stdout.splitlines()[0]
    assert first.startswith("::error file=tests/corpus/force_limit.yaml,line=7,col=18,"
                            "title=impedtool force-limit::peak force 21")


def test_sarif_format(in_root):
    sarif = json.loads(run("tests/corpus", "--format", "sarif").stdout)
    assert sarif["version"] == "2.1.0"
    run0 = sarif["runs"][0]
    from impedtool.check.formats import PSEUDO_RULES

    assert {r["id"] for r in run0["tool"]["driver"]["rules"]} == set(RULES) | set(PSEUDO_RULES)
    result = next(r for r in run0["results"] if r["ruleId"] == "chamfer-jam")
    region = result["locations"][0]["physicalLocation"]["region"]
    assert (region["startLine"], region["startColumn"]) == (7, 15)


def test_list_rules_documents_every_rule_with_examples(in_root):
    result = run("--list-rules")
    assert result.exit_code == 0
    for rule in RULES.values():
        assert f"{rule.id} ({rule.severity})" in result.stdout
        assert "Passes" in rule.doc
        assert "Fails" in rule.doc


def test_config_in_pyproject(tmp_path, monkeypatch):
    monkeypatch.delenv("GITHUB_ACTIONS", raising=False)
    (tmp_path / "designs").mkdir()
    (tmp_path / "designs" / "a.yaml").write_text((CORPUS / "force_limit.yaml").read_text())
    (tmp_path / "pyproject.toml").write_text('[tool.impedtool]\npaths = ["designs"]\n')
    monkeypatch.chdir(tmp_path)
    assert run().exit_code == 1
    (tmp_path / "pyproject.toml").write_text(
        '[tool.impedtool]\npaths = ["designs"]\nignore = ["force-limit"]\n')
    assert run().exit_code == 0


def test_file_level_suppression(in_root, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("# impedtool: ignore-file[chamfer-jam] accepted: a compliant wrist helps\n"
                    + (CORPUS / "chamfer_jam.yaml").read_text())
    result = run(spec)
    assert result.exit_code == 0
    assert "1 suppressed" in result.stdout


def test_check_runs_in_parallel_with_the_same_result(in_root, tmp_path):
    for i in range(40):
        (tmp_path / f"s{i:02d}.yaml").write_text((CORPUS / "force_limit.yaml").read_text())
    serial = run(tmp_path, "--jobs", "1", "--format", "json")
    parallel = run(tmp_path, "--jobs", "2", "--format", "json")
    assert json.loads(serial.stdout) == json.loads(parallel.stdout)
    assert len(json.loads(serial.stdout)["problems"]) == 40


def test_shipped_specs_directory_exists():
    assert (SPECS / "planar_insertion.yaml").is_file()


def test_sarif_is_relative_to_the_repository_whatever_the_directory(tmp_path):
    from tests.support import run_process

    inside = json.loads(run_process("check", "tests/corpus", "--format", "sarif").stdout)
    elsewhere = json.loads(run_process("check", str(CORPUS), "--format", "sarif",
                                       cwd=tmp_path).stdout)
    for report in (inside, elsewhere):
        run0 = report["runs"][0]
        assert run0["originalUriBaseIds"]["%SRCROOT%"]["uri"] == ROOT.as_uri() + "/"
        first = run0["results"][0]
        location = first["locations"][0]["physicalLocation"]["artifactLocation"]
        assert location["uriBaseId"] == "%SRCROOT%"
        assert location["uri"].startswith("tests/corpus/")
        assert len(first["partialFingerprints"]["impedtoolFinding/v1"]) == 32
        for rule in run0["tool"]["driver"]["rules"]:
            short = rule["shortDescription"]["text"]
            assert short.endswith("."), short  # whole sentences, not cut at a line end
            assert rule["help"]["text"]
    assert [r["partialFingerprints"] for r in inside["runs"][0]["results"]] == \
        [r["partialFingerprints"] for r in elsewhere["runs"][0]["results"]]


def _extras(model, path="sarif"):
    """Every key of the document that the SARIF 2.1.0 object model does not define."""
    from pydantic import BaseModel

    found = [f"{path}.{k}" for k in (model.model_extra or {})]
    for name in type(model).model_fields:
        value = getattr(model, name)
        items = value if isinstance(value, list) else list(value.values()) \
            if isinstance(value, dict) else [value]
        for i, item in enumerate(items):
            if isinstance(item, BaseModel):
                found += _extras(item, f"{path}.{name}[{i}]")
    return found


def test_sarif_validates_against_the_sarif_2_1_0_object_model(in_root):
    # sarif-pydantic encodes the SARIF 2.1.0 schema's objects (types, required properties,
    # enumerations) as pydantic models; the official JSON schema is not shipped with a Python
    # package this project can depend on, so this is the second method.
    from sarif_pydantic import Sarif

    document = json.loads(run("tests/corpus", "--format", "sarif").stdout)
    sarif = Sarif.model_validate(document)
    assert sarif.version == "2.1.0"
    # result.suppressions is SARIF 2.1.0's (oasis-tcs/sarif-spec issue 370 discusses it), but
    # sarif-pydantic's Result does not model it: checked by hand against the spec's object.
    extras = _extras(sarif)
    assert [e for e in extras if not e.endswith(".suppressions")] == []
    for result in document["runs"][0]["results"]:
        for suppression in result.get("suppressions", []):
            assert suppression["kind"] in ("inSource", "external")
            assert set(suppression) <= {"kind", "status", "justification", "location", "guid",
                                        "properties"}
    rules = sarif.runs[0].tool.driver.rules
    assert rules and all(r.help is not None and r.short_description is not None for r in rules)


def _monorepo(tmp_path):
    """A repository whose project lives in a subdirectory (robots/pyproject.toml), with a spec
    whose name has a space and a '#', and a trial's side-car beside its CSV."""
    repo = tmp_path / "mono"
    (repo / ".git").mkdir(parents=True)
    project = repo / "robots"
    (project / "specs" / "trials").mkdir(parents=True)
    (project / "pyproject.toml").write_text("[project]\nname = 'robots'\n")
    (project / "specs" / "bad jam #2.yaml").write_text((CORPUS / "force_limit.yaml").read_text())
    (project / "specs" / "trials" / "t01.csv").write_text("t,y\n0,0\n")
    (project / "specs" / "trials" / "t01.yaml").write_text("impedance: {y: {stiffness: 1}}\n")
    return repo, project


def test_sarif_in_a_monorepo_points_at_the_repository_path_percent_encoded(tmp_path):
    # Run from the project's directory: the URI is relative to git's top level, not to the
    # nearest pyproject.toml, and percent-encoded (RFC 3986 uri-reference, checked by
    # rfc3986-validator through jsonschema's format checker); every result's rule is in
    # `rules`; the fingerprint does not change when a value in the message does.
    import jsonschema

    from tests.support import run_process

    repo, project = _monorepo(tmp_path)
    out = run_process("check", "specs", "--format", "sarif", cwd=project)
    document = json.loads(out.stdout)
    run0 = document["runs"][0]
    assert run0["originalUriBaseIds"]["%SRCROOT%"]["uri"] == repo.resolve().as_uri() + "/"
    uris = {r["locations"][0]["physicalLocation"]["artifactLocation"]["uri"]
            for r in run0["results"]}
    assert uris == {"robots/specs/bad%20jam%20%232.yaml"}  # the side-car is not checked
    checker = jsonschema.FormatChecker()
    assert "uri-reference" in checker.checkers
    for uri in uris:
        jsonschema.validate(uri, {"type": "string", "format": "uri-reference"},
                            format_checker=checker)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate("robots/specs/bad jam #2.yaml#x",
                            {"type": "string", "format": "uri-reference"}, format_checker=checker)
    described = {r["id"] for r in run0["tool"]["driver"]["rules"]}
    assert {"yaml-syntax", "unreadable", "internal-error"} <= described
    assert {r["ruleId"] for r in run0["results"]} <= described
    fingerprint = run0["results"][0]["partialFingerprints"]["impedtoolFinding/v1"]
    spec = project / "specs" / "bad jam #2.yaml"
    spec.write_text(spec.read_text().replace("20 N/cm", "25 N/cm"))
    again = json.loads(run_process("check", "specs", "--format", "sarif", cwd=project).stdout)
    changed = again["runs"][0]["results"][0]
    assert changed["message"]["text"] != run0["results"][0]["message"]["text"]
    assert changed["partialFingerprints"]["impedtoolFinding/v1"] == fingerprint
    # --sarif-root overrides git's top level.
    rooted = json.loads(run_process("check", "specs", "--format", "sarif", "--sarif-root",
                                    str(project), cwd=project).stdout)
    assert rooted["runs"][0]["results"][0]["locations"][0]["physicalLocation"][
        "artifactLocation"]["uri"] == "specs/bad%20jam%20%232.yaml"


def test_github_annotations_attach_from_a_subdirectory_and_a_summary_is_written(tmp_path):
    # The runner attaches only absolute paths or paths relative to $GITHUB_WORKSPACE
    # (actions/runner ActionCommandManager.cs): never '../specs/...'.
    import os


    repo, project = _monorepo(tmp_path)
    summary = tmp_path / "summary.md"
    summary.write_text("earlier step\n")
    env = {**os.environ, "GITHUB_ACTIONS": "true", "GITHUB_WORKSPACE": str(repo),
           "GITHUB_STEP_SUMMARY": str(summary)}
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "impedtool", "check", ".."],
                         capture_output=True, text=True, cwd=project / "specs" / "trials", env=env,
                         timeout=120)
    annotations = [line for line in out.stdout.splitlines() if line.startswith("::")]
    assert annotations and all("file=robots/specs/bad jam #2.yaml" in a for a in annotations)
    text = summary.read_text()
    assert text.startswith("earlier step\n")  # appended, as the runner expects
    assert "## impedtool check" in text and "`robots/specs/bad jam #2.yaml`" in text
    assert "| file | line | severity | rule | message |" in text
    # Outside GITHUB_WORKSPACE: absolute.
    env["GITHUB_WORKSPACE"] = str(tmp_path / "elsewhere")
    out = subprocess.run([sys.executable, "-m", "impedtool", "check", ".."],
                         capture_output=True, text=True, cwd=project / "specs" / "trials", env=env,
                         timeout=120)
    first = next(line for line in out.stdout.splitlines() if line.startswith("::"))
    assert f"file={(project / 'specs').resolve().as_posix()}/bad jam #2.yaml" in first


def test_exclude_and_trial_sidecars(tmp_path):
    # A trial's side-car (a YAML beside a CSV of the same name) is not a spec: `check specs/`
    # passes it over; `--exclude` and [tool.impedtool] exclude leave out what they match; a
    # file named on the command line is still checked.
    from tests.support import run_process

    _, project = _monorepo(tmp_path)
    found = json.loads(run_process("check", "specs", "--format", "json", cwd=project).stdout)
    assert [Path(f).name for f in found["files"]] == ["bad jam #2.yaml"]
    named = json.loads(run_process("check", "specs/trials/t01.yaml", "--format", "json",
                                   cwd=project).stdout)
    assert {p["rule"] for p in named["problems"]} == {"schema"}
    (project / "specs" / "draft.yaml").write_text("name: draft\nimpedance: {x: {stiffness: x}}\n")
    out = run_process("check", "specs", "--exclude", "draft.yaml", "--format", "json",
                      cwd=project)
    assert [Path(f).name for f in json.loads(out.stdout)["files"]] == ["bad jam #2.yaml"]
    (project / "pyproject.toml").write_text("[project]\nname = 'robots'\n"
                                            "[tool.impedtool]\nexclude = ['*draft*']\n")
    out = run_process("check", "specs", "--format", "json", cwd=project)
    assert [Path(f).name for f in json.loads(out.stdout)["files"]] == ["bad jam #2.yaml"]


def test_first_sentence_keeps_equation_references_whole():
    from impedtool.check.formats import first_sentence
    from impedtool.check.rules import RULES

    assert first_sentence("It jams (eq. 4-16) unless K is larger. More.") == \
        "It jams (eq. 4-16) unless K is larger."
    short = first_sentence(RULES["chamfer-jam"].doc)
    assert "(eq." not in short or short.count("(") == short.count(")")


def test_a_misalignment_in_the_wrong_unit_reads_as_one(tmp_path):
    """Issue 40: 0.6 (m) of misalignment for a 12 mm peg: `chamfer-jam` said the design
    'tolerates friction up to -0.768' and `plausible-units` was silent."""
    spec = tmp_path / "mis.yaml"
    spec.write_text("""\
name: misaligned
task:
  axes:
    z: {max_position_error: 3 mm, force_limit: 40 N}
  insertion:
    insertion_axis: y
    lateral_axis: z
    chamfer_angle: 45 deg
    friction: 0.2
    lateral_misalignment: 0.6
    chamfer_end_depth: 1.5 mm
    slot_end_depth: 20 mm
    reference_final_depth: 25 mm
impedance:
  y: {stiffness: 2000 N/m, damping: 400 N*s/m}
  z: {stiffness: 500 N/m, damping: 400 N*s/m}
simulation:
  peg: {width: 12 mm}
""")
    result = run(spec, "--select", "chamfer-jam,plausible-units")
    assert result.exit_code == 1
    jam = next(line for line in result.stdout.splitlines() if "chamfer-jam" in line)
    assert "at any friction, even none" in jam and "up to -" not in jam
    assert "plausible-units lateral misalignment 0.6 m" in result.stdout
