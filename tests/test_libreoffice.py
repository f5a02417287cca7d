"""The results workbook opened and recalculated by a real spreadsheet
program: LibreOffice headless converts it (open, recalculate, save) without
errors, and the values read back from its copy equal the JSON results.
.ci/run installs LibreOffice (Debian's libreoffice-calc); elsewhere the test
is skipped when it is missing."""

import json
import os
import shutil
import subprocess

import openpyxl
import pytest

from metronet import cli

SOFFICE = shutil.which("soffice") or shutil.which("libreoffice")


# Under CI (CI=true) a missing LibreOffice fails the test instead of skipping it.
@pytest.mark.skipif(SOFFICE is None and not os.environ.get("CI"),
                    reason="LibreOffice is not installed (CI installs it)")
def test_results_workbook_survives_libreoffice(tmp_path):
    assert SOFFICE, "LibreOffice (soffice) is not installed"
    survey = tmp_path / "sled.json"
    assert cli.main(["simulate", "rocket-sled", str(survey), "--markers", "120"]) == 0
    assert cli.main(["adjust", str(survey), "-o", str(tmp_path / "r.json")]) == 0
    assert cli.main(["adjust", str(survey), "-o", str(tmp_path / "r.xlsx")]) == 0
    out = tmp_path / "lo"
    command = [SOFFICE, "--headless", "--norestore", f"-env:UserInstallation=file://{tmp_path}/profile",
               "--convert-to", "xlsx:Calc MS Excel 2007 XML", "--outdir", str(out), str(tmp_path / "r.xlsx")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    wb = openpyxl.load_workbook(out / "r.xlsx", data_only=True)
    res = json.loads((tmp_path / "r.json").read_text())
    summary = {r[0]: r[1] for r in wb["Summary"].iter_rows(min_row=2, values_only=True)}
    assert summary["sigma0"] == pytest.approx(res["summary"]["sigma0"], rel=1e-12)
    assert summary["dof"] == res["summary"]["dof"]
    # The verdict as a surveyor reads it, and the chart's data in chainage order (markers only).
    assert summary["verdict"].startswith("global test passed: sigma0" if res["summary"]["global_test_passed"]
                                         else "global test FAILED: sigma0")
    assert f"sigma0 {res['summary']['sigma0']:.3f}" in summary["verdict"]
    chain = [r[1] for r in wb["Chainage"].iter_rows(min_row=2, values_only=True)]
    assert chain == sorted(chain) and len(chain) == sum(p["role"] == "marker" for p in res["points"])
    header = [c.value for c in wb["Points"][1]]
    rows = {r[0]: dict(zip(header, r)) for r in wb["Points"].iter_rows(min_row=2, values_only=True)}
    for p in res["points"]:
        for k in ("x_mm", "y_mm", "z_mm", "sx_mm"):
            assert rows[p["id"]][k] == pytest.approx(p[k], rel=1e-12, abs=1e-9), (p["id"], k)
    # One row per reading component (JAG3D's layout), a header filtering them.
    components = sum(1 for o in res["observations"] for k in o if k.startswith("sigma_") and o[k] is not None)
    assert len(wb["Observations"]["A"]) == components + 1
    assert wb["Observations"].auto_filter.ref
    assert "Charts" in wb.sheetnames
