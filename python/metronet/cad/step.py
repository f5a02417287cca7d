r"""STEP (AP242 or AP214) of a scene through cadquery and its OCP binding of
Open CASCADE; millimetres. Needs the extra: `pip install metronet[cad]`.

The file is one assembly, the scene's name at its root, with a child
assembly per group (markers, temporary, scale_bars, control, applied,
stations, poses, and if asked spheres and ellipsoids). Every point is a
part of its own, named by its id, holding a vertex at its coordinates; the
vertex's CARTESIAN_POINT carries the name as well. Spheres (an SMR's
diameter, say: one part `SMR_D38.1` instanced at every point) and
confidence ellipsoids (a part `<id>_ell95_x100` each: confidence 95 %,
semi-axes times 100) sit in their own groups, every instance named by its
point's id. Every frame is an assembly named by the frame, placed by the
frame's origin and axes (its AXIS2_PLACEMENT_3D; in AP242 also a named
coordinate system, step_properties), holding its triad: the parts
`<frame>_X`, `<frame>_Y`, `<frame>_Z`, each an arrow of edges (`axis_mm`
long) coloured red, green and blue. Scale bars are edges between their ends.

The light file (big networks): a group's points are one part, its vertices
written as text into the one Open CASCADE wrote (step_text), each
CARTESIAN_POINT named by its point; spheres and ellipsoids are one part
each, of solids named by their points (step_ellipsoids); its frames share
one triad, the part
`triad` (the three arrows, every edge a sub-shape coloured by its axis),
every instance named `<frame>_triad`.

Names are written as ISO 10303-21 strings: printable ASCII as it is (the
writer doubles apostrophes), everything else, and the backslash, in
`\X2\..\X0\` (`\X4\` beyond the Basic Multilingual Plane) escapes, so
that `Punkt-ä` reads back as `Punkt-ä`. Open CASCADE's own names pass
through a narrow string and would come out double UTF-8: the assembly is
built with ASCII keys and the names set on the STEP entities afterwards.

Open CASCADE writes reals with 13 significant digits by default, 1e-6 mm
at a kilometre; metronet writes the file with 17 (the STEP writer's float
format), so coordinates come back to the last bit of the double."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..errors import MetronetError, require_extra
from . import step_ellipsoids, step_properties, step_text
from .scene import GROUPS, Point, Scene
from .step_ellipsoids import Ellipsoid
from .step_properties import Value

SCHEMAS = {"AP242": "AP242DIS", "AP214": "AP214IS"}
#: A frame's axes as CAD systems colour them: x red, y green, z blue.
AXIS_COLOURS = {"X": (0.9, 0.1, 0.1), "Y": (0.1, 0.7, 0.1), "Z": (0.1, 0.2, 0.9)}
#: An axis's arrowhead: its length and half-width, in parts of the axis's length.
ARROWHEAD = (0.12, 0.04)
#: The ellipsoids' opacity: see-through, so that they do not hide their points.
ELLIPSOID_ALPHA = 0.35
COLOURS = {"markers": (0.1, 0.3, 0.9), "temporary": (0.95, 0.55, 0.1), "scale_bars": (0.1, 0.7, 0.2),
           "control": (0.85, 0.1, 0.1), "applied": (0.1, 0.3, 0.9), "stations": (0.3, 0.3, 0.3),
           "poses": (0.5, 0.1, 0.6), "ellipsoids": (0.9, 0.8, 0.1),
           "spheres": (0.75, 0.75, 0.8), "target_points": (0.1, 0.3, 0.9), "source_points": (0.5, 0.5, 0.5),
           "residuals": (0.85, 0.1, 0.1)}


def _arrow(cq, k: int, length: float):
    """The frame's axis k (0, 1, 2: x, y, z) as an arrow of edges: a shaft
    of `length` from the origin and four barbs back from its tip, so that
    its direction reads from any side."""
    e, u, w = (np.roll(np.eye(3), -k, axis=0)[j] * length for j in range(3))
    tip, back = cq.Vector(*e), e * (1 - ARROWHEAD[0])
    barbs = [cq.Edge.makeLine(tip, cq.Vector(*(back + s * ARROWHEAD[1] * v))) for v in (u, w) for s in (1, -1)]
    return cq.Compound.makeCompound([cq.Edge.makeLine(cq.Vector(0, 0, 0), tip), *barbs])


def _triad(cq, axis_mm: float):
    """The light file's triad: one shape of the three arrows (`axis_mm`
    long), and the arrows (coloured once written, _curve_colours)."""
    arrows = [_arrow(cq, k, axis_mm) for k in range(3)]
    return cq.Compound.makeCompound(arrows), arrows


def _location(cq, origin, rotation):
    from OCP.gp import gp_Trsf

    r, t = rotation, origin
    trsf = gp_Trsf()
    trsf.SetValues(*r[0], t[0], *r[1], t[1], *r[2], t[2])
    return cq.Location(trsf)


def write_step(scene: Scene, path: Path, *, schema: str = "AP242", sphere_mm: Optional[float] = None,
               ellipsoids: bool = False, ellipsoid_scale: float = 1.0, axis_mm: float = 100.0,
               light: bool = False) -> None:
    """Write `scene` as a STEP file. `sphere_mm`: diameter of a sphere at
    every point (an SMR: 38.1); `ellipsoids`: every point's confidence
    ellipsoid, its semi-axes multiplied by `ellipsoid_scale`; `axis_mm`: the
    length of the frames' axes; `light`: a group's points as one part of
    named vertices (each CARTESIAN_POINT named by its point), not a part
    each: for big networks, which CAD systems import in seconds."""
    cq = require_extra("cadquery", "STEP export")
    from OCP.BRepBuilderAPI import BRepBuilderAPI_GTransform, BRepBuilderAPI_NurbsConvert
    from OCP.gp import gp_GTrsf, gp_Mat, gp_XYZ

    if schema not in SCHEMAS:
        raise ValueError(f"schema must be one of {', '.join(SCHEMAS)}")
    names = _Names()
    root = cq.Assembly(name=names.key(scene.name))
    groups = {}

    def group(name: str):
        if name not in groups:
            groups[name] = cq.Assembly(name=names.key(name))
        return groups[name]

    colours = {axis: cq.Color(*rgb) for axis, rgb in AXIS_COLOURS.items()}
    # The light file's frames share one triad, the part `triad` (a part, or an instance, per frame costs Open
    # CASCADE milliseconds and FreeCAD an object).
    triad, names.triad_arrows = _triad(cq, axis_mm) if light else (None, [])
    for f in scene.frames:
        # An assembly of its own for every frame, placed as the frame, holding its three axes: parts of their
        # own (a shared shape would be one part, named after the first frame, and CAD systems label by parts);
        # in the light file the shared triad.
        key = names.key(f.name, frame=True)
        frame = cq.Assembly(name=key, loc=_location(cq, f.origin, f.rotation))
        if triad is not None:
            instance = names.key("triad", f"{f.name}_triad", within=key)
            names.triad_key = names.triad_key or instance  # (Open CASCADE names the part by its first instance)
            frame.add(triad, name=instance)
        for k, axis in enumerate("XYZ") if triad is None else ():
            frame.add(_arrow(cq, k, axis_mm), name=names.key(f"{f.name}_{axis}"), color=colours[axis])
        (root if f.group == "frames" else group(f.group)).add(frame)
    if light:
        for kind in dict.fromkeys(p.group for p in scene.points):
            # One vertex through Open CASCADE; the group's points written as text in its place (step_text).
            members = [p for p in scene.points if p.group == kind]
            key = names.key(f"{kind}_points", attributes=[("role", _role(kind))])
            names.point_sets[key] = members
            group(kind).add(cq.Compound.makeCompound([cq.Vertex.makeVertex(*members[0].xyz)]), name=key,
                            color=cq.Color(*COLOURS.get(kind, (0.2, 0.2, 0.2))))
    for p in scene.points if not light else ():
        group(p.group).add(cq.Compound.makeCompound([cq.Vertex.makeVertex(*p.xyz)]),
                           name=names.key(p.id, vertices=[p.id], attributes=_attributes(p)),
                           color=cq.Color(*COLOURS.get(p.group, (0.2, 0.2, 0.2))))
    unit = cq.Solid.makeSphere(1.0, angleDegrees1=-90).wrapped if ellipsoids or (sphere_mm and light) else None

    def solids(kind: str, part: str, copies: List[Ellipsoid], colour) -> None:
        """The light file's spheres or ellipsoids: one part of solids, written as copies of the unit sphere's
        (step_ellipsoids); a conversion of its own for each part (one shape in two parts is written once)."""
        key = names.key(part)
        names.solid_sets[key] = copies
        group(kind).add(cq.Shape.cast(BRepBuilderAPI_NurbsConvert(unit, True).Shape()), name=key, color=colour)

    smr = f"SMR_D{sphere_mm:g}" if sphere_mm else ""
    if sphere_mm and light and scene.points:
        solids("spheres", f"spheres_{smr}", [Ellipsoid(step_string(f"{p.id}_{smr}"), p.xyz, np.eye(3) * sphere_mm / 2)
                                             for p in scene.points], cq.Color(*COLOURS["spheres"]))
    elif sphere_mm:
        # One sphere, instanced at every point (apart from the vertex: Open CASCADE drops a free vertex written
        # beside a solid).
        sphere = cq.Solid.makeSphere(sphere_mm / 2, angleDegrees1=-90)
        for p in scene.points:
            group("spheres").add(sphere, name=names.key(smr, p.id), loc=_location(cq, p.xyz, np.eye(3)),
                                 color=cq.Color(*COLOURS["spheres"]))
    for kind in dict.fromkeys(b.group for b in scene.bars):
        # Scale bars in an assembly `bars` of their group; residual vectors as parts of theirs.
        edges = cq.Assembly(name=names.key("bars")) if kind == "scale_bars" else group(kind)
        for b in (b for b in scene.bars if b.group == kind):
            edges.add(cq.Edge.makeLine(cq.Vector(*b.a), cq.Vector(*b.b)), name=names.key(b.id),
                      color=cq.Color(*COLOURS[kind]))
        if kind == "scale_bars":
            group("scale_bars").add(edges)
    if ellipsoids:
        ell = f"ell{100 * scene.confidence:g}" if scene.confidence else "ell"
        ell += f"_x{ellipsoid_scale:g}"
        placed = [p for p in scene.points if p.semi_axes is not None and p.semi_axes.any()]  # (none: held)
        semi = {p.id: np.maximum(p.semi_axes * ellipsoid_scale, 1e-9) for p in placed}
        if light and placed:
            solids("ellipsoids", f"ellipsoids_{ell}", [Ellipsoid(step_string(f"{p.id}_{ell}"), p.xyz,
                                                                 p.axes.T * semi[p.id]) for p in placed],
                   cq.Color(*COLOURS["ellipsoids"], ELLIPSOID_ALPHA))
        for p in placed if not light else ():
            g = gp_GTrsf()
            a, b, c = semi[p.id]
            g.SetVectorialPart(gp_Mat(a, 0, 0, 0, b, 0, 0, 0, c))
            g.SetTranslationPart(gp_XYZ(0, 0, 0))
            shape = cq.Shape.cast(BRepBuilderAPI_GTransform(unit, g, True).Shape())
            group("ellipsoids").add(shape, name=names.key(f"{p.id}_{ell}", p.id),
                                    loc=_location(cq, p.xyz, p.axes.T),
                                    color=cq.Color(*COLOURS["ellipsoids"], ELLIPSOID_ALPHA))
    for g in groups.values():
        root.add(g)
    description = list(scene.description)
    if ellipsoids:
        description.append(f"ellipsoids at confidence {scene.confidence:g}, semi-axes x {ellipsoid_scale:g}"
                           if scene.confidence else f"ellipsoids: semi-axes x {ellipsoid_scale:g}")
    Path(path).write_bytes(_step_bytes(root, names, SCHEMAS[schema], scene.name, description))


class _Names:
    """ASCII keys for the assembly's parts and instances, and the names
    they stand for: a part's (its PRODUCT's) and an instance's (its
    NEXT_ASSEMBLY_USAGE_OCCURRENCE's), and which parts are points."""

    def __init__(self):
        self.part: Dict[str, str] = {}
        self.instance: Dict[str, str] = {}
        #: a part of points: the names of its vertices, in order
        self.vertices: Dict[str, List[str]] = {}
        #: a point part's user-defined attributes (step_properties)
        self.attributes: Dict[str, List[Tuple[str, Value]]] = {}
        #: a frame's part: its name, as a STEP string
        self.frames: Dict[str, str] = {}
        #: a light file's parts of solids (spheres, ellipsoids), by key: the solids, copies of its one
        self.solid_sets: Dict[str, List[Ellipsoid]] = {}
        #: a light file's part of a group's points: the points (written as text)
        self.point_sets: Dict[str, List[Point]] = {}
        #: an instance's name by its parent's key and its part's name, where Open CASCADE loses it (a part
        #: instanced in several assemblies: the light file's triad)
        self.within: Dict[Tuple[str, str], str] = {}
        #: the light file's triad's arrows, X, Y, Z, and the key its part is named by
        self.triad_arrows: List = []
        self.triad_key: Optional[str] = None

    def key(self, part: str, instance: Optional[str] = None, vertices: Optional[List[str]] = None,
            attributes: Optional[List[Tuple[str, Value]]] = None, frame: bool = False,
            within: Optional[str] = None) -> str:
        key = f"k{len(self.part)}"
        self.part[key] = part
        self.instance[key] = part if instance is None else instance
        if within is not None:
            self.within[(within, part)] = self.instance[key]
        if vertices is not None:
            self.vertices[key] = vertices
        if attributes:
            self.attributes[key] = attributes
        if frame:
            self.frames[key] = step_string(part)
        return key


def _role(group: str) -> str:
    """The role of a group's points: the network's, or the group's name."""
    return {group: role for role, group in GROUPS.items()}.get(group, group)


def _attributes(p: Point) -> List[Tuple[str, Value]]:
    """A point part's user-defined attributes: its role (the network's, or
    its group) and its standard deviations where the results give them."""
    out: List[Tuple[str, Value]] = [("role", _role(p.group))]
    if p.sigma is not None:
        out += [(f"s{axis}_mm", float(s)) for axis, s in zip("xyz", p.sigma) if np.isfinite(s)]
    return out


def step_string(text: str) -> str:
    """`text` as the content of an ISO 10303-21 string (10303-21:2016,
    7.3.3): printable ASCII but the backslash as it is (apostrophes are
    doubled by the writer), the rest in \\X2\\ (UCS-2) or \\X4\\ (beyond)
    escapes closed by \\X0\\."""
    if text.isascii() and text.isprintable() and "\\" not in text:  # (most names: as they are)
        return text
    out, run, wide = [], [], None

    def close():
        if run:
            out.append(("\\X4\\" if wide else "\\X2\\") + "".join(run) + "\\X0\\")
            run.clear()

    for ch in text:
        code = ord(ch)
        if 0x20 <= code <= 0x7E and ch != "\\":
            close()
            out.append(ch)
            continue
        four = code > 0xFFFF
        if run and four != wide:
            close()
        wide = four
        run.append(f"{code:08X}" if four else f"{code:04X}")
    close()
    return "".join(out)


def _step_bytes(assembly, names: _Names, schema: str, name: str, description) -> bytes:
    """The STEP text of an assembly: Open CASCADE's XCAF writer with names,
    colours and layers, the points' names on their CARTESIAN_POINTs, reals
    written with 17 significant digits, and a header naming the file
    `name`, metronet as the originating system, and `description` (lines)
    as its FILE_DESCRIPTION."""
    from cadquery.occ_impl.assembly import toCAF
    from OCP.Interface import Interface_Static
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_Controller, STEPControl_StepModelType
    from OCP.StepData import StepData_StepWriter
    from OCP.XSControl import XSControl_WorkSession

    _, doc = toCAF(assembly, True)
    _curve_colours(doc, names)
    STEPControl_Controller.Init_s()
    session = XSControl_WorkSession()
    writer = STEPCAFControl_Writer(session, False)
    writer.SetColorMode(True)
    writer.SetLayerMode(True)
    writer.SetNameMode(True)
    Interface_Static.SetCVal_s("write.step.schema", schema)
    Interface_Static.SetCVal_s("xstep.cascade.unit", "MM")
    Interface_Static.SetCVal_s("write.step.unit", "MM")
    Interface_Static.SetIVal_s("write.surfacecurve.mode", 1)
    if not writer.Transfer(doc, STEPControl_StepModelType.STEPControl_AsIs):
        raise MetronetError("Open CASCADE could not translate the assembly to STEP")
    model = writer.Writer().Model()
    entities = step_properties.Entities(model)
    properties = step_properties.Properties(names.attributes, names.frames, schema == SCHEMAS["AP242"])
    properties.gather(entities)  # (by the keys, before the names replace them)
    templates = {key: step_ellipsoids.template_solid(entities, key) for key in names.solid_sets}
    point_sets = _curve_sets(entities, names.point_sets)
    _name_entities(entities, names)
    _header(writer.Writer().Model(), name, description)
    step = StepData_StepWriter(writer.Writer().Model())
    step.FloatWriter().SetFormat("%.16E")
    step.SendModel(session.Protocol())
    out = io.BytesIO()
    step.Print(out)
    text, lines = out.getvalue(), properties.entities(model.NbEntities() + 1)
    if not templates and not point_sets:
        return step_properties.insert(text, lines)
    # The light file's solids and points: edits of the writer's text, its entities found once, and entities
    # added, numbered on from the properties' (a copy of a solid is a block of them).
    spans, edits, first = step_text.spans_of(text), {}, model.NbEntities() + 1 + len(lines)
    for key, template in templates.items():
        copies, first = step_ellipsoids.replicate(text, spans, template, names.solid_sets[key], first, edits)
        lines += copies
    if point_sets:
        more, points, first = step_text.point_sets(text, spans, point_sets, first)
        edits.update(more)
        lines += points
    return step_text.edited(text, spans, edits, lines)


def _curve_sets(entities: step_properties.Entities,
                parts: Dict[str, List[Point]]) -> List[Tuple[int, List[str], List]]:
    """For each light point part (by its key): the number of the one
    GEOMETRIC_CURVE_SET Open CASCADE wrote for it, and its points' names
    (STEP strings) and coordinates."""
    from OCP.StepShape import StepShape_GeometricCurveSet

    out = []
    for key, _, rep in entities.parts:
        members = parts.get(key)
        if members is None:
            continue
        (curve_set,) = [rep.ItemsValue(k) for k in range(1, rep.NbItems() + 1)
                        if isinstance(rep.ItemsValue(k), StepShape_GeometricCurveSet)]
        out.append((entities.number(curve_set), [step_string(p.id) for p in members],
                    [p.xyz.tolist() for p in members]))
    if len(out) != len(parts):
        raise MetronetError(f"STEP: {len(out)} point sets written for {len(parts)} groups")
    return out


def _curve_colours(doc, names: _Names) -> None:
    """A part of edges alone (a triad's axis, a scale bar, a residual
    vector) coloured as curves, which CAD systems draw edges in (cadquery
    colours every part's surfaces; Open CASCADE writes the colour on each
    edge's curve set); the light file's triad's arrows' edges, its
    sub-shapes, coloured by their axes."""
    from OCP.Quantity import Quantity_Color, Quantity_TypeOfColor
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_LabelSequence
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.XCAFDoc import XCAFDoc_ColorType, XCAFDoc_DocumentTool

    shapes, colours = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main()), XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    labels = TDF_LabelSequence()
    shapes.GetShapes(labels)
    surface, curve = XCAFDoc_ColorType.XCAFDoc_ColorSurf, XCAFDoc_ColorType.XCAFDoc_ColorCurv
    for i in range(1, labels.Length() + 1):
        label, colour, name = labels.Value(i), Quantity_Color(), TDataStd_Name()
        shape = shapes.GetShape_s(label)
        if (colours.GetColor_s(label, surface, colour) and TopExp_Explorer(shape, TopAbs_EDGE).More()
                and not TopExp_Explorer(shape, TopAbs_FACE).More()):
            colours.UnSetColor(label, surface)
            colours.SetColor(label, colour, curve)
        if (names.triad_key and label.FindAttribute(TDataStd_Name.GetID_s(), name)
                and name.Get().ToExtString() == names.triad_key):
            for arrow, axis in zip(names.triad_arrows, "XYZ"):
                rgb = Quantity_Color(*AXIS_COLOURS[axis], Quantity_TypeOfColor.Quantity_TOC_RGB)
                for edge in arrow.Edges():
                    colours.SetColor(shapes.AddSubShape(label, edge.wrapped), rgb, curve)


def _header(model, name: str, description) -> None:
    from OCP.APIHeaderSection import APIHeaderSection_MakeHeader
    from OCP.Interface import Interface_HArray1OfHAsciiString
    from OCP.TCollection import TCollection_HAsciiString

    from .. import __version__

    header = APIHeaderSection_MakeHeader(model)
    header.SetName(TCollection_HAsciiString(step_string(name)))
    header.SetOriginatingSystem(TCollection_HAsciiString(f"metronet {__version__}"))
    header.SetAuthorValue(1, TCollection_HAsciiString(""))
    header.SetOrganizationValue(1, TCollection_HAsciiString(""))
    header.SetPreprocessorVersion(TCollection_HAsciiString(f"metronet {__version__} (Open CASCADE)"))
    if description:
        lines = Interface_HArray1OfHAsciiString(1, len(description))
        for k, line in enumerate(description, start=1):
            lines.SetValue(k, TCollection_HAsciiString(step_string(line)))
        header.SetDescription(lines)
    header.Apply(model)


def _name_entities(entities: step_properties.Entities, names: _Names) -> None:
    """Put the names the keys stand for on the STEP entities (the model's,
    in order): every
    point's CARTESIAN_POINT (after its part, so that the name survives a CAD
    system that flattens the assembly), then each PRODUCT (id and name) and
    each instance (NEXT_ASSEMBLY_USAGE_OCCURRENCE; a group's, which Open
    CASCADE leaves unnamed, after its part)."""
    from OCP.StepBasic import StepBasic_Product
    from OCP.StepRepr import StepRepr_NextAssemblyUsageOccurrence
    from OCP.StepShape import StepShape_GeometricCurveSet
    from OCP.TCollection import TCollection_HAsciiString

    for key, _, rep in entities.parts:
        if key not in names.vertices:
            continue
        points = []
        for k in range(1, rep.NbItems() + 1):
            item = rep.ItemsValue(k)
            if isinstance(item, StepShape_GeometricCurveSet):
                points += [item.ElementsValue(j).Point() for j in range(1, item.NbElements() + 1)
                           if item.ElementsValue(j).CaseNumber() == 1]
        if len(points) != len(names.vertices[key]):
            raise MetronetError(f"STEP: {len(points)} vertices written for the {len(names.vertices[key])} points "
                                f"of {names.part[key]}")
        for point, name in zip(points, names.vertices[key]):
            point.SetName(TCollection_HAsciiString(step_string(name)))
    def product(definition) -> str:
        return definition.Formation().OfProduct().Name().ToCString()

    instances = [e for e in entities.all if isinstance(e, StepRepr_NextAssemblyUsageOccurrence)]
    within = [names.within.get((product(e.RelatingProductDefinition()),
                                names.part.get(product(e.RelatedProductDefinition()), ""))) for e in instances]
    for entity in entities.all:
        if isinstance(entity, StepBasic_Product):
            key = entity.Name().ToCString()
            if key in names.part:
                text = TCollection_HAsciiString(step_string(names.part[key]))
                entity.SetId(text)
                entity.SetName(text)
    for entity, name in zip(instances, within):
        key = entity.Name().ToCString()
        if name is not None or key in names.instance:
            entity.SetName(TCollection_HAsciiString(step_string(names.instance[key] if name is None else name)))
        elif not key:  # a group's instance: named after its part
            entity.SetName(entity.RelatedProductDefinition().Formation().OfProduct().Name())
