"""Write the Excel templates in templates/ from the document schemas
(python/metronet/schema.py) and their example rows. Run from the repository
root after changing a schema:  python tools/make_templates.py"""

from pathlib import Path

from metronet import templates
from metronet.schema import DOCUMENTS

if __name__ == "__main__":
    out = Path(__file__).resolve().parent.parent / "templates"
    out.mkdir(exist_ok=True)
    for kind in DOCUMENTS:
        templates.write(kind, out / f"{kind}.xlsx")
        print(out / f"{kind}.xlsx")
