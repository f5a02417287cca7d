"""Benchmark: a network workbook with about 100 000 observation rows (a
simulated rocket sled of 33 500 markers): writing the survey workbook,
reading it (calamine, as metronet does, against openpyxl's read-only mode in
the same run), and writing the results workbook (rust_xlsxwriter, as
metronet does, against XlsxWriter in constant-memory mode writing the same
cells with the same formats in the same run), and the HTML report of the
same results. Targets: read within 5 s, write the survey within 10 s, the
results workbook within 5 s, the report within 5 s (issue 14).

    make bench   (or: python bench/excel_bench.py)
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import openpyxl

from metronet import network, report, simulate
from metronet.documents import network as network_document
from metronet.io import excel, files, numbers
from metronet.io.output import write_atomic
from metronet.io.schema import NETWORK
from metronet.io.tables import validate

OUT = Path(__file__).parent / "out"


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def cells(sheets):
    """Each sheet's header, units and rows of cells (a record as key and
    value rows, a column of k numbers as k cells): the baseline's input,
    made before it is timed."""
    out = []
    for name, table in sheets:
        if table.shape == "record":
            out.append((name, ["key", "value"], ["", ""], list(table.record().items())))
            continue
        rows = []
        for r in table.rows():
            row = []
            for v in r.values():
                row.extend(v if isinstance(v, list) else [v])
            rows.append(row)
        out.append((name, table.header, table.header_units, rows))
    return out


def xlsxwriter_write(path: Path, sheets) -> None:
    """The baseline: the same sheets, cells, column formats and frozen
    header by XlsxWriter (constant memory, no URL check on text)."""
    import xlsxwriter

    wb = xlsxwriter.Workbook(str(path), {"constant_memory": True, "nan_inf_to_errors": True,
                                         "strings_to_urls": False})
    bold, formats = wb.add_format({"bold": True}), {}
    for name, header, units, rows in sheets:
        ws = wb.add_worksheet(name)
        for j, (h, u) in enumerate(zip(header, units)):
            fmt = numbers.excel_format(h, u)
            if fmt and fmt not in formats:
                formats[fmt] = wb.add_format({"num_format": fmt})
            ws.set_column(j, j, max(12, len(h) + 2), formats.get(fmt))
        ws.write_row(0, 0, header, bold)
        ws.freeze_panes(1, 0)
        for n, row in enumerate(rows, start=1):
            ws.write_row(n, 0, row)
    wb.close()


def main() -> None:
    OUT.mkdir(exist_ok=True)
    doc = simulate.rocket_sled_tables(markers=33_500, seed=1)
    rows = len(doc["observations"])
    survey = OUT / "big-survey.xlsx"
    t_write, _ = timed(lambda: files.save_document(survey, doc, force=True))
    t_read, raw = timed(lambda: excel.read(survey))
    t_validate, _ = timed(lambda: validate(raw, NETWORK))

    def openpyxl_read():
        wb = openpyxl.load_workbook(survey, read_only=True, data_only=True)
        n = sum(1 for ws in wb.worksheets for _ in ws.iter_rows(values_only=True))
        wb.close()
        return n

    t_openpyxl, _ = timed(openpyxl_read)
    net = network.Network(validate(raw, NETWORK))
    t_adjust, result = timed(net.adjust)
    res = result.results()
    out = OUT / "big-results.xlsx"
    t_results, _ = timed(lambda: files.save(out, res, network_document.sheets, [survey], force=True,
                                            charts=network_document.charts))
    page = OUT / "big-report.html"
    t_report, _ = timed(lambda: write_atomic(page, report.writer("network", res, survey.name), True))
    baseline = OUT / "big-results-xlsxwriter.xlsx"
    prepared = cells(network_document.sheets(res))
    t_xlsxwriter, _ = timed(lambda: xlsxwriter_write(baseline, prepared))
    print(f"network workbook with {rows:,} observation rows ({len(doc['points']):,} points)")
    print(f"  write the survey workbook   {t_write:6.2f} s   (target 10 s)")
    print(f"  read it with calamine       {t_read:6.2f} s   (target 5 s); openpyxl read-only {t_openpyxl:.2f} s: "
          f"calamine {t_openpyxl / t_read:.1f}x faster")
    print(f"  validate the tables         {t_validate:6.2f} s")
    print(f"  adjust                      {t_adjust:6.2f} s")
    print(f"  write the results workbook  {t_results:6.2f} s   (target 5 s); XlsxWriter, the same cells "
          f"{t_xlsxwriter:.2f} s: {t_xlsxwriter / t_results:.1f}x faster")
    print(f"  write the HTML report       {t_report:6.2f} s   (target 5 s; {page.stat().st_size / 1e6:.1f} MB)")
    (OUT / "excel.json").write_text(json.dumps({
        "observation_rows": rows, "write_survey_s": t_write, "read_calamine_s": t_read,
        "read_openpyxl_s": t_openpyxl, "validate_s": t_validate, "adjust_s": t_adjust,
        "write_results_s": t_results, "write_results_xlsxwriter_s": t_xlsxwriter,
        "write_report_s": t_report}, indent=1))
    for f in (survey, out, baseline, page):
        f.unlink()


if __name__ == "__main__":
    main()
