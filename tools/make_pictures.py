"""The pictures of docs/reports.md: each kind of HTML report as headless
Chromium shows it, and the results workbook's Summary and Charts sheets as
LibreOffice prints them (pdftoppm, Debian's poppler-utils, turns the pages
into PNG). Run from the repository: python tools/make_pictures.py."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

from metronet import cli

PICTURES = Path(__file__).resolve().parent.parent / "docs" / "pictures"


def run(*argv) -> None:
    if cli.main([str(a) for a in argv]) != 0:
        sys.exit(f"metronet {' '.join(map(str, argv))} failed")


def screenshot(page: Path, out: Path, height: int) -> None:
    subprocess.run([shutil.which("chromium"), "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    f"--window-size=1200,{height}", f"--screenshot={out}", page.as_uri()], check=True,
                   capture_output=True)
    Image.open(out).convert("RGB").quantize(colors=128).save(out, optimize=True)


def sheet_pages(book: Path, work: Path) -> list:
    """The workbook printed by LibreOffice, page by page as PNG."""
    subprocess.run(["soffice", "--headless", "--norestore", f"-env:UserInstallation=file://{work}/profile",
                    "--convert-to", "pdf", "--outdir", str(work), str(book)], check=True, capture_output=True)
    subprocess.run(["pdftoppm", "-png", "-r", "80", str(work / (book.stem + ".pdf")), str(work / "page")],
                   check=True)
    return sorted(work.glob("page-*.png"))


def main() -> None:
    PICTURES.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        run("demo", work / "demo")
        demo = work / "demo"
        run("adjust", demo / "rocket-sled.xlsx", "-o", work / "n.json", "--report", work / "network.html")
        run("transform", demo / "transform.xlsx", "-o", work / "t.json", "--report", work / "transform.html")
        run("pose", demo / "laser-target.json", "-o", work / "p.json", "--report", work / "pose.html")
        for kind, height in (("network", 2300), ("transform", 2000), ("pose", 1500)):
            screenshot(work / f"{kind}.html", PICTURES / f"report-{kind}.png", height)
        # A short survey, so that the workbook prints in a few pages.
        run("simulate", "rocket-sled", work / "short.xlsx", "--markers", "150")
        run("adjust", work / "short.xlsx", "-o", work / "short-results.xlsx")
        pages = sheet_pages(work / "short-results.xlsx", work)
        for page, name in ((pages[0], "workbook-summary.png"), (pages[-1], "workbook-charts.png")):
            Image.open(page).convert("RGB").quantize(colors=128).save(PICTURES / name, optimize=True)
    print(f"pictures in {PICTURES}")


if __name__ == "__main__":
    main()
