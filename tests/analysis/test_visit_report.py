"""`pvitune report`: one self-contained HTML file with each trial's figure, metrics, the paper's values, the
configuration, what changed between trials and the calibrations' quality."""

from __future__ import annotations

import re

import pytest

from pvitune.analysis import analyse
from pvitune.analysis.paper import PAPER_RESULTS
from pvitune.analysis.report import ROWS, format_value
from pvitune.cli import main
from pvitune.recording import write_recording

from .recordings import sim_trials

PATIENT = "Jane Doe <test & co>"


@pytest.fixture(scope="module")
def visit(tmp_path_factory):
    """Three trials of one visit, each in another format (the pvic trial's stiffness raised in mid stance), and the
    report on them."""
    tmp_path = tmp_path_factory.mktemp("visit")
    trials = sim_trials()
    files = []
    for i, (name, fmt) in enumerate((("passive", "parquet"), ("pvic", "csv"), ("hvc_high", "mcap"))):
        rec = trials[name]
        rec.meta.update(patient=PATIENT, device_id="osl-left-3", started=f"2026-03-02T09:{10 * i:02d}:00+01:00")
        if name == "pvic":
            knots = rec.meta["config"]["impedance"]["stiffness"]
            knots["value"] = [v * 1.25 if 30 <= p <= 50 else v for p, v in zip(knots["pct"], knots["value"])]
        files.append(write_recording(tmp_path / "visit" / f"{name}.{fmt}", rec))
    out = tmp_path / "out" / "report.html"
    assert main(["report", *map(str, files), "-o", str(out)]) == 0
    return trials, files, out


def sections(page: str) -> list[str]:
    return page.split('<section class="trial"')[1:]


def test_the_report_is_one_self_contained_file(visit):
    _, _, out = visit
    assert [p.name for p in out.parent.iterdir()] == ["report.html"]
    page = out.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    assert 'src="http' not in page and "<link" not in page and "@import" not in page and "src=" not in page
    assert "url(http" not in page
    # the only URLs are the SVG namespace declarations; every href points inside the page
    assert set(re.findall(r'([\w:]+)="https?://', page)) <= {"xmlns", "xmlns:xlink"}
    assert all(h.startswith("#") for h in re.findall(r'href="([^"]*)"', page))
    assert page.count("<svg") == 1 + 3  # all trials together, then one per trial


def test_the_report_names_patient_device_and_date(visit):
    _, _, out = visit
    page = out.read_text()
    assert "Jane Doe &lt;test &amp; co&gt;" in page and PATIENT not in page  # escaped
    assert "osl-left-3" in page and "2026-03-02" in page and "09:20" in page
    assert "Ankle angle (deg)" in page and "dorsiflexion +, plantarflexion \u2212" in page
    assert "Ankle torque (Nm/kg)" in page and "plantarflexing \u2212" in page and "Gait cycle (%)" in page


def test_each_trial_has_its_metrics_and_the_papers_values(visit):
    trials, _, out = visit
    parts = sections(out.read_text())
    assert len(parts) == 3
    for part, name in zip(parts, ("passive", "pvic", "hvc_high")):
        metrics = analyse(trials[name], name).metrics.to_dict()
        for key, _, pattern in ROWS:
            assert f"<td class=num>{format_value(metrics[key], pattern)}</td>" in part, (name, key)
        paper = PAPER_RESULTS[name]
        assert f"<td class=num>{format_value(paper['angle_rmse_deg'], '{:.2f}')}</td>" in part
        assert f"<td class=num>{paper['strides']}</td>" in part
    assert "paper: PVIC" in parts[1] and "paper: PVI-HVC high intent" in parts[2]


def test_changes_between_trials_and_calibration_quality(visit):
    _, _, out = visit
    first, second, third = sections(out.read_text())
    assert "First trial of the report" in first
    assert "Mode: passive \u2192 pvic" in second
    # knots 32..48 % raised by 25 %: the interpolant moves from the knot before to the knot after them
    assert re.search(r"Stiffness curve: changed between 2\d(\.5)? % and 5\d(\.5)? % of the gait cycle; largest "
                     r"change \+0\.025 Nm/deg/kg at 48 % \(0\.1 \u2192 0\.125, \+25 %\)", second), second
    assert "Stiffness curve: changed" in third  # back to the original curve
    assert "Damping curve" not in second.split("<h3>Configuration")[0]
    for part in (first, second, third):
        assert "Phase calibration (CPC)" in part and "strides; gait % of the fitted map" in part
        assert "MVA GAS" in part and "Stiffness curve</dt><dd>0.03 to" in first


def test_bad_inputs_are_one_line(tmp_path, capsys, visit):
    _, files, _ = visit
    assert main(["report", str(files[0]), "-o", str(tmp_path / "one.html")]) == 0
    assert "(1 trial)" in capsys.readouterr().out
    assert main(["report", str(files[0]), "-o", str(tmp_path / "report.pdf")]) == 2
    assert "must end in .html" in capsys.readouterr().err
    assert main(["report", str(files[0]), str(tmp_path / "nope.parquet"), "-o", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert "nope.parquet: no such file" in err and "\n" not in err
    assert not (tmp_path / "r.html").exists()


def test_each_trial_names_what_it_was_compared_with(tmp_path):
    """The reference is each trial's own choice (its metadata): the report names the data set and band per trial
    and cites the data set."""
    from pvitune.analysis.visit_report import ReportTrial, render
    from pvitune.reference import SCHWARTZ2008

    rec = sim_trials()["pvic"]
    rec.meta["reference"] = {"dataset": "schwartz2008", "band": "Free"}
    page = render([ReportTrial(analyse(rec, "pvic"), rec.meta, "pvic.parquet")])
    assert "Schwartz 2008 (children), Free, v* 0.43" in page
    assert SCHWARTZ2008.citation.split(",")[0] in page
