"""`metronet import`: Leica GSI files (docs/datamodel.md, Instrument files).
The files are written here from the public word-index specification of GSI-8
and GSI-16 (the word layout and unit digits in python/metronet/io/gsi.py)."""

import copy
import json
import math

import numpy as np
import pytest
from test_network import _surveyed_with_set_ups, write

import metronet
from metronet import cli
from metronet.io.gsi import word
from metronet.simulate import rocket_sled as simulate_rocket_sled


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
    # (the target height stated with P1 holds on)
    assert o[1] == {"station": "S1", "point": "P2", "hz_deg": 90.0, "v_deg": 90.0, "hd_mm": 12345.67,
                    "target_height_mm": 0.0}
    assert o[2] == {"station": "S1-2", "point": "P1", "hz_gon": 123.45678, "v_gon": -1e-05, "sd_mm": 9999.0,
                    "target_height_mm": 0.0}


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
    assert run("import", tmp_path / "bad.dat", "-o", out) == 2
    assert ("metronet imports .gsi (Leica GSI-8 / GSI-16), .gkf (GNU Gama gama-local input), "
            ".xml (GNU Gama gama-local input), .csv (tracker point lists)") in capsys.readouterr().err


def _tracker_points(doc):
    """Every tracker station's readings as the points in its frame, written
    out here: x = sd sin v cos hz, y = sd sin v sin hz, z = sd cos v (hz
    counter-clockwise, as the simulation gives it)."""
    trackers = {s["id"] for s in doc["stations"] if s["instrument"] == "AT402"}
    out = {}
    for o in doc["observations"]:
        if o["station"] in trackers:
            hz, v, sd = math.radians(o["hz_deg"]), math.radians(o["v_deg"]), o["sd_mm"]
            out.setdefault(o["station"], []).append(
                (o["point"], sd * math.sin(v) * math.cos(hz), sd * math.sin(v) * math.sin(hz), sd * math.cos(v)))
    return out


def test_tracker_point_lists_import_as_cartesian_readings(tmp_path, capsys):
    # The simulated trackers' readings as point lists, one file per station,
    # in the two shapes the software writes: SpatialAnalyzer's (comma,
    # Collection and Group columns, the unit in the headers) and PolyWorks'
    # (semicolon, decimal comma, metres stated with --unit m). Imported, the
    # readings are the points to the last digit written; adjusted with the
    # survey's total station, the import gives what the same readings typed
    # in give, bit for bit.
    doc = simulate_rocket_sled(markers=120, seed=3)
    lists = _tracker_points(doc)
    assert len(lists) >= 3
    (tmp_path / "sa").mkdir()
    (tmp_path / "pw").mkdir()
    for station, rows in sorted(lists.items()):
        (tmp_path / "sa" / f"{station}.csv").write_text("Collection,Group,Point Name,X (mm),Y (mm),Z (mm)\n" + "".join(
            f"A,{station},{p},{x!r},{y!r},{z!r}\n" for p, x, y, z in rows))
        (tmp_path / "pw" / f"{station}.txt").write_text("Name;X;Y;Z\n" + "".join(
            f"{p};{x / 1000!r};{y / 1000!r};{z / 1000!r}\n".replace(".", ",") for p, x, y, z in rows))
    stations = sorted(lists)
    out = tmp_path / "trackers.json"
    assert run("import", *(tmp_path / "sa" / f"{s}.csv" for s in stations), "-o", out) == 0
    got = json.loads(out.read_text())
    assert [s["id"] for s in got["stations"]] == stations
    want = [(s, p, x, y, z) for s in stations for p, x, y, z in lists[s]]
    assert [(o["station"], o["point"], o["x_mm"], o["y_mm"], o["z_mm"]) for o in got["observations"]] == want
    metres = tmp_path / "metres.json"
    assert run("import", *(tmp_path / "pw" / f"{s}.txt" for s in stations), "-o", metres, "--unit", "m",
               "--decimal", ",") == 0
    got_m = json.loads(metres.read_text())
    for o, (_, p, x, y, z) in zip(got_m["observations"], want, strict=True):
        assert o["point"] == p and np.allclose([o["x_mm"], o["y_mm"], o["z_mm"]], [x, y, z], rtol=1e-15, atol=0)
    # Adjusted: the same as the readings typed in.
    typed = {"instruments": [{"id": "tracker", "kind": "laser_tracker"}],
             "stations": [{"id": s, "instrument": "tracker", "levelled": False} for s in stations],
             "points": [{"id": p, "role": "marker"} for p in dict.fromkeys(r[1] for r in want)],
             "observations": [{"station": s, "point": p, "x_mm": x, "y_mm": y, "z_mm": z} for s, p, x, y, z in want]}
    model = next(i for i in doc["instruments"] if i["id"] == "AT402")

    def surveyed(trackers):
        """The simulated survey with the trackers' readings these."""
        d = copy.deepcopy(doc)
        d["observations"] = [o for o in d["observations"] if o["station"] not in lists] + trackers["observations"]
        d["instruments"].append(dict(trackers["instruments"][0], point_a_mm=model["point_a_mm"],
                                     point_b_ppm=model["point_b_ppm"]))
        for st in d["stations"]:
            if st["id"] in lists:
                st["instrument"] = "tracker"
        return d

    a = metronet.load_network(write(tmp_path, surveyed(got), "a.json")).adjust()
    b = metronet.load_network(write(tmp_path, surveyed(typed), "b.json")).adjust()
    assert np.array_equal(a.points, b.points) and a.summary["sigma0"] == b.summary["sigma0"]


def test_point_lists_that_cannot_be_read_are_refused_in_one_pass(tmp_path, capsys):
    (tmp_path / "one").mkdir()
    (tmp_path / "LT1.csv").write_text("Name,X,Y,Z\nP1,1.0,2.0,3.0\n")  # no unit
    (tmp_path / "LT2.csv").write_text("Name,X (mm),Y (in),Z (mm)\nP1,1,2,3\n")  # two units
    (tmp_path / "LT3.csv").write_text("Point;X mm;Y mm;Z mm\nP1;1,5;2;3\nP1;1;2;3\nP2;1;2\n")
    (tmp_path / "one" / "LT3.csv").write_text("id,x_mm,y_mm,z_mm\nQ,1,2,3\n")  # a second LT3
    (tmp_path / "LT4.csv").write_text("Name,East,North,Height\nP1,1,2,3\n")  # unknown headers
    (tmp_path / "LT6.csv").write_text("Name,ID,X (mm),Y (mm),Z (mm),x_mm\nP1,1,1,2,3,1\n")  # ambiguous
    out = tmp_path / "out.json"
    inputs = [tmp_path / f"LT{i}.csv" for i in (1, 2, 3)] + [tmp_path / "one" / "LT3.csv"] + [
        tmp_path / f"LT{i}.csv" for i in (4, 6)]
    assert run("import", *inputs, "-o", out) == 2
    err = capsys.readouterr().err
    for where, message in [
        ("LT1.csv, line 1", "no unit: the coordinates' headers name none"),
        ("LT2.csv, line 1", "the coordinates' headers name two units (in, mm)"),
        ("LT3.csv, line 2, column 'x'", "'1,5' is not a number (a decimal comma? give --decimal ,)"),
        ("LT3.csv, line 3, column 'name'", "point P1 again (first at line 2)"),
        ("LT3.csv, line 4", "3 cells, the header has 4 or more"),
        ("one/LT3.csv", "a second file of station LT3"),
        ("LT4.csv, line 1", "no column for x, y, z in the header (Name, East, North, Height)"),
        ("LT6.csv, line 1", "2 columns could be name (Name, ID): say which with --columns"),
        ("LT6.csv, line 1", "2 columns could be x (X (mm), x_mm): say which with --columns"),
    ]:
        assert f"{where}: {message}" in err, (where, err)
    assert not out.exists()
    # Named columns by number, over a file without a header.
    (tmp_path / "LT5.csv").write_text("P1,9,1.5,2.5,3.5\nP2,9,4,5,6\n")
    assert run("import", tmp_path / "LT5.csv", "-o", out, "--columns", "1,3,4,5", "--unit", "mm") == 0
    assert [o["x_mm"] for o in json.loads(out.read_text())["observations"]] == [1.5, 4.0]


def test_gsi_target_heights_carry_over_in_file_order(tmp_path, capsys):
    # A target height stated on its own, on a set-up or on a measurement
    # holds for the measurements after it until stated again (as the
    # instrument keeps it); none before any is stated. An instrument height
    # on a measurement other than its set-up's is refused.
    lines = [
        word(11, "0001", "S1", 8) + word(88, "..10", 1500, 8),
        word(11, "0002", "P1", 8) + word(21, ".102", 100, 8),  # none stated yet
        word(11, "0003", "H", 8) + word(87, "..10", 1300, 8),  # on its own
        word(11, "0004", "P2", 8) + word(21, ".102", 200, 8),
        word(11, "0005", "S2", 8) + word(88, "..10", 1600, 8) + word(87, "..10", 2000, 8),  # on a set-up
        word(11, "0006", "P3", 8) + word(21, ".102", 300, 8),
        word(11, "0007", "P4", 8) + word(21, ".102", 400, 8) + word(87, "..10", 0, 8),  # on a measurement
        word(11, "0008", "P5", 8) + word(21, ".102", 500, 8) + word(88, "..10", 1600, 8),
    ]
    (tmp_path / "h.gsi").write_text("\n".join(lines) + "\n")
    assert run("import", tmp_path / "h.gsi", "-o", tmp_path / "h.json") == 0
    got = json.loads((tmp_path / "h.json").read_text())
    assert [(o["point"], o.get("target_height_mm")) for o in got["observations"]] == [
        ("P1", None), ("P2", 1300.0), ("P3", 2000.0), ("P4", 0.0), ("P5", 0.0)]
    assert "H" not in {p["id"] for p in got["points"]}
    lines[7] = word(11, "0008", "P5", 8) + word(21, ".102", 500, 8) + word(88, "..10", 1650, 8)
    (tmp_path / "h.gsi").write_text("\n".join(lines) + "\n")
    assert run("import", tmp_path / "h.gsi", "-o", tmp_path / "h2.json") == 2
    assert "h.gsi, line 8, column 'word 88': instrument height 1650.0 mm, its set-up's (line 5) 1600.0" in \
        capsys.readouterr().err


def test_point_list_cells_may_be_quoted(tmp_path):
    # A quoted name may hold the delimiter (csv quoting), read whole.
    (tmp_path / "LT1.csv").write_text('Name,X mm,Y mm,Z mm\n"Nest, 1",1,2,3\n"Nest ""B""",4,5,6\n')
    assert run("import", tmp_path / "LT1.csv", "-o", tmp_path / "o.json") == 0
    got = json.loads((tmp_path / "o.json").read_text())["observations"]
    assert [(o["point"], o["x_mm"], o["z_mm"]) for o in got] == [("Nest, 1", 1.0, 3.0), ('Nest "B"', 4.0, 6.0)]
