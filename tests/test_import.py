"""`metronet import`: Leica GSI files (docs/datamodel.md, Instrument files).
The files are written here from the public word-index specification of GSI-8
and GSI-16 (the word layout and unit digits in python/metronet/io/gsi.py)."""

import json

import numpy as np
import pytest
from test_network import _surveyed_with_set_ups, write

import metronet
from metronet import cli
from metronet.io.gsi import word


def run(*argv):
    return cli.main([str(a) for a in argv])


def gsi16(doc):
    """The survey's set-ups and readings as a GSI-16 file: hz clockwise in
    gon to 1e-5 (0.1 mgon), v likewise, lengths in 0.1 mm (unit 6), station
    coordinates from its point's, heights from the document."""
    marks = {p["id"]: p for p in doc["points"]}
    lines, block = [], 0
    for st in doc["stations"]:
        block += 1
        p = marks[st["point"]]
        xyz = [p.get(f"{a}_mm") for a in "xyz"]
        coordinates = "".join(word(wi, "..16", round(v * 10)) for wi, v in zip((84, 85, 86), xyz)) if xyz[0] else ""
        lines.append(f"*{word(11, f'{block:04d}', st['point'])}{coordinates}"
                     f"{word(88, '..16', round(st['instrument_height_mm'] * 10))}")
        for o in doc["observations"]:
            if o["station"] != st["id"]:
                continue
            block += 1
            hz = round((360.0 - o["hz_deg"]) % 360.0 / 0.9 * 1e5)
            v = round(o["v_deg"] / 0.9 * 1e5)
            distance = (word(31, "..06", round(o["sd_mm"] * 10)) if "sd_mm" in o else
                        word(32, "..06", round(o["hd_mm"] * 10)))
            lines.append(f"*{word(11, f'{block:04d}', o['point'])}{word(21, '.102', hz)}{word(22, '.102', v)}"
                         f"{distance}{word(87, '..16', round(o['target_height_mm'] * 10))}")
    return "\n".join(lines) + "\n"


def test_a_gsi16_survey_imports_as_its_readings(tmp_path, capsys):
    # The survey of test_network written as an instrument records it (GSI-16,
    # gon to 0.1 mgon, 0.1 mm), imported: a station per set-up over its mark
    # with its height, every reading in file order, hz clockwise. The
    # readings are the document's to the file's resolution; filled with the
    # document's instrument figures and datum, the import adjusts to the
    # document's points within what the rounding moves them.
    doc, truth, _ = _surveyed_with_set_ups()
    source = tmp_path / "survey.gsi"
    source.write_text(gsi16(doc))
    out = tmp_path / "survey.json"
    assert run("import", source, "-o", out) == 0
    assert "4 set-ups" in capsys.readouterr().out
    got = json.loads(out.read_text())
    assert got["instruments"] == [{"id": "GSI", "kind": "total_station", "hz_direction": "cw"}]
    # (a station is named after its point; TS4 re-occupies S3)
    named = {"TS1": "S1", "TS2": "S2", "TS3": "S3", "TS4": "S3-2"}
    assert [(s["id"], s["point"], s["instrument_height_mm"]) for s in got["stations"]] == [
        (named[s["id"]], s["point"], pytest.approx(s["instrument_height_mm"], abs=0.05)) for s in doc["stations"]]
    assert len(got["observations"]) == len(doc["observations"])
    for a, b in zip(got["observations"], doc["observations"]):
        assert (a["station"], a["point"]) == (named[b["station"]], b["point"])
        assert (360 - a["hz_gon"] * 0.9) % 360 == pytest.approx(b["hz_deg"], abs=0.5e-5 * 0.9 + 1e-9)
        assert a["v_gon"] * 0.9 == pytest.approx(b["v_deg"], abs=0.5e-5 * 0.9 + 1e-9)
        assert a["sd_mm"] == pytest.approx(b["sd_mm"], abs=0.05)
        assert a["target_height_mm"] == pytest.approx(b["target_height_mm"], abs=0.05)
    got["instruments"] = [dict(doc["instruments"][0], id="GSI", hz_direction="cw")]
    ids = {p["id"]: p for p in doc["points"]}
    got["points"] = [ids[p["id"]] for p in got["points"]]  # the control marks
    got["settings"] = doc["settings"]
    result = metronet.load_network(write(tmp_path, got, "filled.json")).adjust()
    reference = metronet.load_network(write(tmp_path, doc, "doc.json")).adjust()
    got_xyz = dict(zip(result.network.point_ids, result.points))
    want_xyz = dict(zip(reference.network.point_ids, reference.points))
    assert set(got_xyz) == set(want_xyz) == set(truth)
    assert max(np.linalg.norm(got_xyz[p] - want_xyz[p]) for p in truth) < 0.5
    assert result.summary["dof"] == reference.summary["dof"]


def test_gsi8_units_and_set_ups_as_recorded(tmp_path, capsys):
    # Hand-written GSI-8: d-m-s (unit 4: DDD.MMSSS), mil (5), decimal
    # degrees (3); international feet (1: 0.001 ft), mm (0) and 0.01 mm (8);
    # a zero slope distance is no distance (the horizontal one is read); a
    # re-occupied point gets a new station; what the instrument derives
    # (32 beside 31, 33, 81-83) is passed over with a warning.
    lines = [
        word(11, "0001", "S1", 8) + word(84, "..10", 100000, 8) + word(85, "..10", 200000, 8)
        + word(86, "..10", 5000, 8) + word(88, "..10", 1500, 8),
        word(11, "0002", "P1", 8) + word(21, ".104", 9030155, 8) + word(22, ".104", 8959300, 8)
        + word(31, "..01", 32808, 8) + word(32, "..01", 32800, 8) + word(87, "..10", 0, 8),
        word(11, "0003", "P2", 8) + word(21, ".105", 16000000, 8) + word(22, ".103", 9000000, 8)
        + word(31, "..08", 0, 8) + word(32, "..08", 1234567, 8) + word(33, "..08", 100, 8),
        word(11, "0004", "S1", 8) + word(84, "..10", 100000, 8) + word(85, "..10", 200000, 8)
        + word(86, "..10", 5000, 8) + word(88, "..10", 1610, 8),
        word(11, "0005", "P1", 8) + word(21, ".102", 12345678, 8) + word(22, ".102", -1, 8)
        + word(31, "..00", 9999, 8) + word(81, "..10", 1, 8) + word(41, "....", "CODE7", 8),
        word(41, "0006", "TRACK", 8) + word(42, "....", "RAIL", 8),
    ]
    source = tmp_path / "field.gsi"
    source.write_text("\n".join(lines) + "\n")
    assert run("import", source, "-o", tmp_path / "field.json") == 0
    err = capsys.readouterr().err
    assert "3 record(s) also carry what the instrument derives" in err
    got = json.loads((tmp_path / "field.json").read_text())
    assert [(s["id"], s["point"], s["instrument_height_mm"]) for s in got["stations"]] == [
        ("S1", "S1", 1500.0), ("S1-2", "S1", 1610.0)]
    assert got["points"][0] == {"id": "S1", "role": "marker", "x_mm": 100000.0, "y_mm": 200000.0, "z_mm": 5000.0}
    o = got["observations"]
    assert o[0] == {"station": "S1", "point": "P1", "hz_dms": "90-30-15.5", "v_dms": "89-59-30.0",
                    "sd_mm": pytest.approx(32808 * 0.3048, rel=1e-15), "target_height_mm": 0.0}
    assert o[1] == {"station": "S1", "point": "P2", "hz_deg": 90.0, "v_deg": 90.0, "hd_mm": 12345.67}
    assert o[2] == {"station": "S1-2", "point": "P1", "hz_gon": 123.45678, "v_gon": -1e-05, "sd_mm": 9999.0}


def test_gsi_problems_are_located_by_line_and_word(tmp_path, capsys):
    lines = [
        word(11, "0001", "P0", 8) + word(21, ".102", 100, 8),  # before any set-up
        word(11, "0002", "S1", 8) + word(88, "..10", 1500, 8),
        word(11, "0003", "P1", 8) + word(21, ".102", 100, 8) + word(25, ".102", 5, 8),  # 25: not read
        word(11, "0004", "P2", 8) + "22.102+0123 ",  # a broken word
        word(11, "0005", "P3", 8) + word(21, ".109", 100, 8),  # no such angle unit
        word(11, "0006", "P4", 8) + word(33, "..00", 100, 8),  # a height difference alone
        word(11, "0007", "P5", 8) + word(31, "..00", "12A45678", 8),  # not a number
        word(21, ".102", 100, 8),  # no point id
    ]
    source = tmp_path / "bad.gsi"
    source.write_text("\n".join(lines) + "\n")
    out = tmp_path / "bad.json"
    assert run("import", source, "-o", out) == 2
    err = capsys.readouterr().err
    for line, where, message in [
        (1, "", "a measurement before any set-up"),
        (3, ", column 'word 25'", "word 25 is not one metronet reads"),
        (4, "", "'22.102+0123' is not a GSI-8 word"),
        (5, ", column 'word 21'", "unit digit '9' is not an angle unit (2, 3, 4, 5)"),
        (6, ", column 'word 33'", "a height difference without the distance and angles it comes from"),
        (7, ", column 'word 31'", "'12A45678' is not a number"),
        (8, "", "a record without a point id (word 11)"),
    ]:
        assert f"bad.gsi, line {line}{where}: {message}" in err, (line, err)
    assert "7 problem(s)" in err and not out.exists()
    assert run("import", tmp_path / "bad.txt", "-o", out) == 2
    assert "metronet imports .gsi" in capsys.readouterr().err
