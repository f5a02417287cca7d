"""Write the Excel templates shipped in the package (python/metronet/templates/)
from the document schemas (python/metronet/io/schema.py, the core's
declarations) and their example rows. Run from the repository root after
changing a schema:  python tools/make_templates.py"""

from pathlib import Path

from metronet.io import templates

if __name__ == "__main__":
    out = Path(__file__).resolve().parent.parent / "python" / "metronet" / "templates"
    out.mkdir(exist_ok=True)
    for kind in templates.COMMANDS:  # the documents with a template
        templates.write(kind, out / f"{kind}.xlsx")
        print(out / f"{kind}.xlsx")
