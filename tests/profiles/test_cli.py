"""`pvitune profile validate|show`: exit codes and output lines."""

from __future__ import annotations

import subprocess
import sys

import yaml

from pvitune.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["profile", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_validate_ok_is_one_line(capsys, tmp_path, example_text):
    path = tmp_path / "example.yaml"
    path.write_text(example_text)
    code, out, err = run(capsys, "validate", str(path))
    assert code == 0 and err == ""
    revision = yaml.safe_load(example_text)["revision"]
    assert out.splitlines() == [f"{path}: OK (Example Patient (synthetic), revision {revision}, pvitune/profile/v1)"]


def test_validate_lists_each_problem_on_its_own_line(capsys, tmp_path, example_text):
    doc = yaml.safe_load(example_text)
    doc["user"]["body_mass_kg"] = 3
    doc["impedance"]["stiffness"]["value"][3] = -0.2
    doc["controller"]["passive"]["bogus"] = 1
    path = tmp_path / "example.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    code, out, err = run(capsys, "validate", str(path))
    assert code == 1
    lines = out.splitlines()
    assert len(lines) == 3
    assert lines[0].startswith("user.body_mass_kg (line ") and lines[0].endswith("): must be >= 20")
    assert lines[1].startswith("impedance.stiffness.value[3] (line ") and lines[1].endswith("): must be >= 0")
    assert lines[2].startswith("controller.passive.bogus (line ") and "is not a known field" in lines[2]
    assert "not a valid profile (3 problems)" in err


def test_validate_syntax_error(capsys, tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text("user:\n  id: [\n")
    code, out, _ = run(capsys, "validate", str(path))
    assert code == 1 and out.startswith("(file) (line 3, column 1): YAML syntax")


def test_validate_migrated_file_says_so_and_misnamed_file_warns(capsys, tmp_path, minimal):
    legacy = {"id": "bob", "name": "Bob", "body_mass_kg": 80, "impedance": minimal["impedance"]}
    path = tmp_path / "robert.yaml"
    path.write_text(yaml.safe_dump(legacy))
    code, out, err = run(capsys, "validate", str(path))
    assert code == 0 and "migrated from pvitune/profile/v0, a save writes pvitune/profile/v1" in out
    assert "warning: user.id is 'bob' but the file is robert.yaml" in err


def test_unreadable_file_is_a_usage_error(capsys, tmp_path):
    code, _, err = run(capsys, "validate", str(tmp_path / "missing.yaml"))
    assert code == 2 and err.startswith("pvitune: cannot read")


def test_show_summarises(capsys, tmp_path, example_text):
    path = tmp_path / "example.yaml"
    path.write_text(example_text)
    code, out, _ = run(capsys, "show", str(path))
    assert code == 0
    rows = {line.split()[0]: line for line in out.splitlines()[1:] if line.startswith("  ") and line.strip()
            and not line.startswith("   ")}
    assert out.startswith("Example Patient (synthetic) (example), 78 kg")
    assert "calibrated 2025-03-12, method fused: 15 strides, mean error" in rows["phase"]
    assert "calibrated 2025-03-12: MVA GAS" in rows["emg"]
    assert rows["impedance"].endswith("stiffness 26 knots, damping 26 knots, theta_eq 26 knots")
    assert "5 entries; last push 2025-03-12T09:31:00Z to sim as config version 3" in rows["history"]


def test_show_of_a_new_profile_and_of_a_broken_one(capsys, tmp_path, minimal):
    path = tmp_path / "alice.yaml"
    path.write_text(yaml.safe_dump(minimal))
    code, out, _ = run(capsys, "show", str(path))
    assert code == 0 and "phase       not calibrated" in out and "0 entries; no push yet" in out
    minimal["user"]["body_mass_kg"] = -1
    path.write_text(yaml.safe_dump(minimal))
    code, out, _ = run(capsys, "show", str(path))
    assert code == 1 and out.startswith("user.body_mass_kg (line")


def test_the_installed_command(tmp_path, example_text):
    good, bad = tmp_path / "example.yaml", tmp_path / "bad.yaml"
    good.write_text(example_text)
    bad.write_text(example_text.replace("schema: pvitune/profile/v1", "schema: pvitune/profile/v7"))
    ok = subprocess.run([sys.executable, "-m", "pvitune", "profile", "validate", str(good)], capture_output=True,
                        text=True, timeout=60)
    refused = subprocess.run([sys.executable, "-m", "pvitune", "profile", "validate", str(bad)],
                             capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and ok.stdout.count("\n") == 1
    assert refused.returncode == 1
    assert refused.stdout.startswith("schema (line 3): 'pvitune/profile/v7' is newer than this pvitune")
