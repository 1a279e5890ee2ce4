"""`interpret analyze`: one JSON object on stdout with --json, the report and the CSV on disk,
a table otherwise, and every string in the report escaped."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from typer.testing import CliRunner

from interpretrt.cli.main import app
from tests.analysis.helpers import small_study

TITLE = "<script>alert('x')</script> Lab & co"


@pytest.fixture(scope="module")
def study_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    data = small_study(seed=9, n_per_condition=3, effects={"unseen": 10.0}, n_withdrawn=1)
    return data.write_csvs(tmp_path_factory.mktemp("cli") / "study")


def test_analyze_json_in_a_subprocess(study_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    completed = subprocess.run(
        [sys.executable, "-c", "from interpretrt.cli.main import main; main()", "analyze",
         str(study_dir), "--out", str(out), "--json", "--title", TITLE, "--alpha", "0.1",
         "--sus-margin", "3"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    result = json.loads(completed.stdout)  # exactly one JSON object and nothing else
    assert isinstance(result, dict)
    for key in ("participants", "excluded", "hypotheses", "nominal", "improvement", "report",
                "results_csv"):
        assert key in result
    assert result["options"]["alpha"] == 0.1 and result["options"]["sus_margin"] == 3.0
    assert result["participants"]["total"]["withdrawn"] == 1
    assert [e["kind"] for e in result["excluded"]] == ["withdrawn"]
    for key in ("H1", "H2", "H3", "H4", "H5", "H6"):
        for field in ("test", "statistic", "p", "supported", "df", "verdict"):
            assert field in result["hypotheses"][key]
    report = Path(result["report"])
    assert report == out.resolve() / "report.html" and Path(result["results_csv"]).is_file()
    html = report.read_text()
    assert html.count('<img alt="') == 7 and 'src="data:image/png;base64,iVBOR' in html
    assert "<script" not in html
    assert "&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt; Lab &amp; co" in html


def test_analyze_a_zip_prints_the_table(study_dir: Path, tmp_path: Path) -> None:
    archive = tmp_path / "study.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for file in study_dir.iterdir():
            zf.write(file, file.name)
    out = tmp_path / "report"
    result = CliRunner().invoke(app, ["analyze", str(archive), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "H2" in result.output and "Results" in result.output
    assert "not analysed: participant" in result.output
    assert (out / "report.html").is_file() and (out / "results.csv").is_file()


def test_analyze_errors(tmp_path: Path) -> None:
    runner = CliRunner()
    missing = runner.invoke(app, ["analyze", str(tmp_path / "none"), "--json"])
    assert missing.exit_code == 1
    assert "does not exist" in json.loads(missing.stdout)["error"]
    bad = runner.invoke(app, ["analyze", str(tmp_path), "--json", "--alpha", "2"])
    assert bad.exit_code == 1 and "alpha" in json.loads(bad.stdout)["error"]
    (tmp_path / "participants.csv").write_text("participant_id,condition\n1,interpret\n")
    plain = runner.invoke(app, ["analyze", str(tmp_path)])
    assert plain.exit_code == 1
    assert "evaluation_runs.csv: is missing" in plain.output
