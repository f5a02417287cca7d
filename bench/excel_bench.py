"""Benchmark: a network workbook with about 100 000 observation rows (a
simulated rocket sled of 33 500 markers): writing the survey workbook,
reading it (calamine, as metronet does, against openpyxl's read-only mode in
the same run), and writing the results workbook. Targets: read within 5 s,
write within 10 s.

    make bench   (or: python bench/excel_bench.py)
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import openpyxl

from metronet import documents, excel, network
from metronet.schema import NETWORK
from metronet.tables import validate

OUT = Path(__file__).parent / "out"


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def main() -> None:
    OUT.mkdir(exist_ok=True)
    doc = network.simulate_rocket_sled(markers=33_500, seed=1)
    rows = len(doc["observations"])
    survey = OUT / "big-survey.xlsx"
    t_write, _ = timed(lambda: documents.save_document(survey, doc, force=True))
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
    res = result.to_dict()
    out = OUT / "big-results.xlsx"
    t_results, _ = timed(lambda: documents.save(out, res, network.sheets, [survey], force=True,
                                                charts=network.charts))
    print(f"network workbook with {rows:,} observation rows ({len(doc['points']):,} points)")
    print(f"  write the survey workbook   {t_write:6.2f} s   (target 10 s)")
    print(f"  read it with calamine       {t_read:6.2f} s   (target 5 s); openpyxl read-only {t_openpyxl:.2f} s: "
          f"calamine {t_openpyxl / t_read:.1f}x faster")
    print(f"  validate the tables         {t_validate:6.2f} s")
    print(f"  adjust                      {t_adjust:6.2f} s")
    print(f"  write the results workbook  {t_results:6.2f} s   (target 10 s)")
    (OUT / "excel.json").write_text(json.dumps({
        "observation_rows": rows, "write_survey_s": t_write, "read_calamine_s": t_read,
        "read_openpyxl_s": t_openpyxl, "validate_s": t_validate, "adjust_s": t_adjust,
        "write_results_s": t_results}, indent=1))
    survey.unlink()
    out.unlink()


if __name__ == "__main__":
    main()
