"""An independent reader for the round-trip tests: a STEP file read with
Open CASCADE's XCAF reader (OCP), every leaf part by its path of instance
names, with its placement (4x4, the product of the locations down the tree),
its vertices and its bounding box in its own frame, and its colours."""

from dataclasses import dataclass

import numpy as np
from OCP.Bnd import Bnd_Box
from OCP.BRep import BRep_Tool
from OCP.BRepAdaptor import BRepAdaptor_Surface
from OCP.BRepBndLib import BRepBndLib
from OCP.IFSelect import IFSelect_ReturnStatus
from OCP.Quantity import Quantity_Color
from OCP.STEPCAFControl import STEPCAFControl_Reader
from OCP.TCollection import TCollection_ExtendedString
from OCP.TDataStd import TDataStd_Name
from OCP.TDF import TDF_Label, TDF_LabelSequence
from OCP.TDocStd import TDocStd_Document
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_SOLID, TopAbs_VERTEX
from OCP.TopExp import TopExp, TopExp_Explorer
from OCP.TopoDS import TopoDS
from OCP.XCAFDoc import XCAFDoc_ColorTool, XCAFDoc_ColorType, XCAFDoc_DocumentTool


@dataclass
class Part:
    placement: np.ndarray
    vertices: list
    #: [[xmin, ymin, zmin], [xmax, ymax, zmax]] in the part's own frame
    box: np.ndarray
    shape: object
    #: (r, g, b) of its curves (edges), or of its surfaces, or None
    colour: object = None
    #: its edges coloured as sub-shapes: ((start, end), (r, g, b)) each
    edge_colours: list = None

    def surface_samples(self, n: int = 12) -> np.ndarray:
        """Points of every face on an n x n grid of its parameters, in the
        part's own frame."""
        return surface_samples(self.shape, n)


def surface_samples(shape, n: int = 12) -> np.ndarray:
    """Points of every face of a shape on an n x n grid of its parameters."""
    out = []
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        surface = BRepAdaptor_Surface(TopoDS.Face_s(explorer.Current()))
        for u in np.linspace(surface.FirstUParameter(), surface.LastUParameter(), n):
            for v in np.linspace(surface.FirstVParameter(), surface.LastVParameter(), n):
                p = surface.Value(u, v)
                out.append((p.X(), p.Y(), p.Z()))
        explorer.Next()
    return np.array(out)


def solids(shape) -> list:
    """The solids of a shape, in order."""
    out = []
    explorer = TopExp_Explorer(shape, TopAbs_SOLID)
    while explorer.More():
        out.append(explorer.Current())
        explorer.Next()
    return out


def _name(label):
    attr = TDataStd_Name()
    return attr.Get().ToExtString() if label.FindAttribute(TDataStd_Name.GetID_s(), attr) else None


def _matrix(location):
    t = location.Transformation()
    m = np.eye(4)
    for a in range(3):
        for b in range(4):
            m[a, b] = t.Value(a + 1, b + 1)
    return m


def _colour(label, tool):
    """The colour of a part's curves or surfaces, or of its sub-shapes
    (where Open CASCADE's reader puts a colour styled on the edges of a
    compound) when they all have one: linear RGB."""
    subs = TDF_LabelSequence()
    tool.GetSubShapes_s(label, subs)
    found = set()
    for lab in [label] + [subs.Value(i) for i in range(1, subs.Length() + 1)]:
        colour = Quantity_Color()
        for kind in (XCAFDoc_ColorType.XCAFDoc_ColorCurv, XCAFDoc_ColorType.XCAFDoc_ColorSurf):
            if XCAFDoc_ColorTool.GetColor_s(lab, kind, colour):
                found.add((colour.Red(), colour.Green(), colour.Blue()))
                break
        if lab == label and found:
            break
    return found.pop() if len(found) == 1 else None


def _edge_colours(label, tool):
    """The part's edges coloured as sub-shapes (the reader makes a
    sub-shape of each styled curve, a compound of its edge): their ends (in
    the part's frame) and the colour."""
    subs = TDF_LabelSequence()
    tool.GetSubShapes_s(label, subs)
    out = []
    for lab in (subs.Value(i) for i in range(1, subs.Length() + 1)):
        colour = Quantity_Color()
        if not XCAFDoc_ColorTool.GetColor_s(lab, XCAFDoc_ColorType.XCAFDoc_ColorCurv, colour):
            continue
        explorer = TopExp_Explorer(tool.GetShape_s(lab), TopAbs_EDGE)
        while explorer.More():
            edge = TopoDS.Edge_s(explorer.Current())
            ends = [BRep_Tool.Pnt_s(v) for v in (TopExp.FirstVertex_s(edge), TopExp.LastVertex_s(edge))]
            out.append(([(p.X(), p.Y(), p.Z()) for p in ends], (colour.Red(), colour.Green(), colour.Blue())))
            explorer.Next()
    return out


def read(path):
    """{(root, group, ..., name): Part}"""
    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    assert reader.ReadFile(str(path)) == IFSelect_ReturnStatus.IFSelect_RetDone
    reader.Transfer(doc)
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    out = {}

    def walk(label, names, placement):
        if tool.IsAssembly_s(label):
            components = TDF_LabelSequence()
            tool.GetComponents_s(label, components)
            for i in range(1, components.Length() + 1):
                c = components.Value(i)
                referred = TDF_Label()
                tool.GetReferredShape_s(c, referred)
                walk(referred, names + (_name(c),), placement @ _matrix(tool.GetLocation_s(c)))
            return
        shape = tool.GetShape_s(label)
        vertices = []
        explorer = TopExp_Explorer(shape, TopAbs_VERTEX)
        while explorer.More():
            p = BRep_Tool.Pnt_s(TopoDS.Vertex_s(explorer.Current()))
            vertices.append((p.X(), p.Y(), p.Z()))
            explorer.Next()
        box = Bnd_Box()
        BRepBndLib.AddOptimal_s(shape, box, False, False)
        out[names] = Part(placement, vertices, np.array(box.Get()).reshape(2, 3), shape, _colour(label, tool),
                          _edge_colours(label, tool))

    roots = TDF_LabelSequence()
    tool.GetFreeShapes(roots)
    for i in range(1, roots.Length() + 1):
        walk(roots.Value(i), (_name(roots.Value(i)),), np.eye(4))
    return out


def metadata(path):
    """{part name: {attribute: value}}: the user-defined attributes Open
    CASCADE's reader finds (its metadata mode: TDataStd_NamedData on each
    part's label), strings and reals."""
    from OCP.TDataStd import TDataStd_NamedData

    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    reader.SetMetaMode(True)
    assert reader.ReadFile(str(path)) == IFSelect_ReturnStatus.IFSelect_RetDone
    reader.Transfer(doc)
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    labels = TDF_LabelSequence()
    tool.GetShapes(labels)
    out = {}
    for i in range(1, labels.Length() + 1):
        label = labels.Value(i)
        data = TDataStd_NamedData()
        if not label.FindAttribute(TDataStd_NamedData.GetID_s(), data):
            continue
        data.LoadDeferredData()
        values = {}
        for key in ("role", "sx_mm", "sy_mm", "sz_mm"):
            k = TCollection_ExtendedString(key)
            if data.HasString(k):
                values[key] = data.GetString(k).ToExtString()
            elif data.HasReal(k):
                values[key] = data.GetReal(k)
        out[_name(label)] = values
    return out


def coordinate_systems(path):
    """{name: (the product whose shape representation it supplements, its
    location, axis, ref_direction)}: every AXIS2_PLACEMENT_3D in a
    CONSTRUCTIVE_GEOMETRY_REPRESENTATION related to a part's shape
    representation, read from the file's entities by Open CASCADE's STEP
    parser."""
    from OCP.STEPControl import STEPControl_Reader
    from OCP.StepRepr import StepRepr_ConstructiveGeometryRepresentationRelationship
    from OCP.StepShape import StepShape_ShapeDefinitionRepresentation

    reader = STEPControl_Reader()
    assert reader.ReadFile(str(path)) == IFSelect_ReturnStatus.IFSelect_RetDone
    model = reader.StepModel()
    entities = [model.Value(i) for i in range(1, model.NbEntities() + 1)]  # kept: one wrapper per entity
    product = {}
    for e in entities:
        if isinstance(e, StepShape_ShapeDefinitionRepresentation):
            pd = e.Definition().PropertyDefinition().Definition().ProductDefinition()
            product[id(e.UsedRepresentation())] = pd.Formation().OfProduct().Name().ToCString()
    out = {}
    for e in entities:
        if not isinstance(e, StepRepr_ConstructiveGeometryRepresentationRelationship):
            continue
        assert e.Name().ToCString() == "supplemental geometry"
        supplemental = e.Rep2()
        for k in range(1, supplemental.NbItems() + 1):
            a = supplemental.ItemsValue(k)
            ratios = [[d.DirectionRatiosValue(j) for j in (1, 2, 3)] for d in (a.Axis(), a.RefDirection())]
            location = [a.Location().CoordinatesValue(j) for j in (1, 2, 3)]
            out[a.Name().ToCString()] = (product[id(e.Rep1())], location, *ratios)
    return out
