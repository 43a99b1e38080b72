"""`pvitune demo` from an installed wheel, in a folder that is not the source checkout: the example patient (package
data) is what the device runs and the dashboard's active profile."""

from __future__ import annotations

import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest

from ..common import REPO, demo_process, new_page


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The wheel built from this checkout, installed (without dependencies: the test's venv has them) in a folder."""
    folder = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(folder), str(REPO)], check=True, timeout=300, capture_output=True)
    wheel = next(folder.glob("pvitune-*.whl"))
    site = folder / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
                   check=True, timeout=300, capture_output=True)
    return site


def test_the_wheel_ships_its_data_and_the_demo_opens_the_example_patient(installed: Path, tmp_path: Path,
                                                                         browser) -> None:  # type: ignore[no-untyped-def]
    env = {**os.environ, "PYTHONPATH": str(installed), "PYTHONUNBUFFERED": "1",
           "XDG_STATE_HOME": str(tmp_path / "state")}
    where = subprocess.run([sys.executable, "-c", "import pvitune, pvitune.reference as r; print(pvitune.__file__);"
                            "print(r.load_reference('Slow').toe_off_pct)"], env=env, cwd=tmp_path,
                           capture_output=True, text=True, check=True, timeout=60).stdout
    assert where.startswith(str(installed)), where
    with contextmanager(demo_process)([], env=env, cwd=tmp_path) as demo:
        assert "virtual patient (profile example.yaml)" in demo.output, demo.output
        copy = tmp_path / "state" / "pvitune" / "demo-profiles" / "example.yaml"
        assert copy.is_file(), "the demo's patient is copied to the demo's own profiles folder"
        page = new_page(browser)
        try:
            page.goto(demo.url)
            page.locator("[data-testid=status-strip][data-connected='1']").wait_for()
            page.get_by_role("tab", name="Profiles").click()
            page.get_by_text("Example Patient").first.wait_for()
        finally:
            page.close()
