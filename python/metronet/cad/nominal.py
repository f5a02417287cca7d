"""Nominal points from a CAD file: the named points of a STEP file, for a
transformation's source (`metronet transform MEASURED --nominal part.step`).

A named point is
- a part holding exactly one vertex (metronet's STEP writes every point so,
  and CAD systems export point features so): its name is its instance's
  (else its part's), its position the vertex;
- a part all of whose faces are spherical (a tooling ball, an SMR): the
  spheres' common centre, named as the part;
- a named spherical or cylindrical feature: the faces of a part sharing a
  name (Open CASCADE reads the names a CAD system gives faces, ADVANCED_FACE
  in the file): their spheres' common centre, or, for cylinders (a hole, a
  pin), the point on their common axis midway along what the faces cover
  (a through hole's centre at mid-plate).
Positions are carried by the placements down the assembly. The faces of one
feature that do not share a centre (or an axis) are refused, located; a
name that holds one position twice (a metronet point and its sphere) is one
point, two different positions a name given twice, refused. Needs the
`cad` extra (Open CASCADE)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..errors import InputError, Problem, require_extra

#: Faces of one feature share a centre or an axis to this, mm (and their
#: axes' directions to this, in radians).
CONCENTRIC_MM = 1e-6
PARALLEL_RAD = 1e-9


def read_points(path: Path) -> List[Tuple[str, np.ndarray]]:
    """The named points of the STEP file `path`, in the file's order, as
    (name, xyz mm); a name given twice, a feature whose faces share no
    centre, or a file without any point, refused."""
    require_extra("cadquery", "nominal points from STEP")
    from OCP.BRep import BRep_Tool
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.Interface import Interface_Static
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_AttributeIterator, TDF_Label, TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopAbs import TopAbs_FACE, TopAbs_VERTEX
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    Interface_Static.SetIVal_s("read.stepcaf.subshapes.name", 1)  # the faces' names (after the reader's defaults)
    if reader.ReadFile(str(path)) != IFSelect_ReturnStatus.IFSelect_RetDone or not reader.Transfer(doc):
        raise InputError(f"{path}: not a STEP file Open CASCADE can read")
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())

    def name(label) -> str:
        # (by its attributes: FindAttribute on a sub-shape label without a
        # name crashes Open CASCADE 7.9 through OCP)
        attributes = TDF_AttributeIterator(label)
        while attributes.More():
            if isinstance(attributes.Value(), TDataStd_Name):
                return attributes.Value().Get().ToExtString()
            attributes.Next()
        return ""

    def faces(shape) -> list:
        out, explorer = [], TopExp_Explorer(shape, TopAbs_FACE)
        while explorer.More():
            out.append(TopoDS.Face_s(explorer.Current()))
            explorer.Next()
        return out

    found: List[Tuple[str, np.ndarray]] = []
    problems: List[Problem] = []

    def place(xyz: np.ndarray, placement) -> np.ndarray:
        from OCP.gp import gp_Pnt

        p = gp_Pnt(*xyz).Transformed(placement)
        return np.array([p.X(), p.Y(), p.Z()])

    def walk(label, instance: str, placement) -> None:
        if tool.IsAssembly_s(label):
            components = TDF_LabelSequence()
            tool.GetComponents_s(label, components)
            for i in range(1, components.Length() + 1):
                c = components.Value(i)
                referred = TDF_Label()
                tool.GetReferredShape_s(c, referred)
                walk(referred, name(c), placement.Multiplied(tool.GetLocation_s(c).Transformation()))
            return
        shape = tool.GetShape_s(label)
        label_name = instance or name(label)
        vertices = []
        explorer = TopExp_Explorer(shape, TopAbs_VERTEX)
        while explorer.More() and len(vertices) < 2:
            vertices.append(BRep_Tool.Pnt_s(TopoDS.Vertex_s(explorer.Current())))
            explorer.Next()
        if len(vertices) == 1 and label_name:
            found.append((label_name, place(np.array([vertices[0].X(), vertices[0].Y(), vertices[0].Z()]),
                                            placement)))
            return
        whole = faces(shape)
        if label_name and whole and all(_kind(f) == "sphere" for f in whole):
            feature(label_name, whole, placement)
        named: Dict[str, list] = {}
        subshapes = TDF_LabelSequence()
        tool.GetSubShapes_s(label, subshapes)
        for i in range(1, subshapes.Length() + 1):
            sub = subshapes.Value(i)
            if name(sub):
                named.setdefault(name(sub), []).extend(
                    f for f in faces(tool.GetShape_s(sub)) if _kind(f) in ("sphere", "cylinder"))
        for feature_name, feature_faces in named.items():
            if feature_faces:
                feature(feature_name, feature_faces, placement)

    def feature(feature_name: str, feature_faces: list, placement) -> None:
        centre, why = _centre(feature_faces)
        if centre is None:
            problems.append(Problem(f"the feature '{feature_name}': {why}", file=str(path)))
        else:
            found.append((feature_name, place(centre, placement)))

    from OCP.gp import gp_Trsf

    roots = TDF_LabelSequence()
    tool.GetFreeShapes(roots)
    for i in range(1, roots.Length() + 1):
        walk(roots.Value(i), name(roots.Value(i)), gp_Trsf())
    points: Dict[str, Tuple[int, np.ndarray]] = {}
    for k, (n, xyz) in enumerate(found):
        if n not in points:
            points[n] = (k, xyz)
        elif np.max(np.abs(points[n][1] - xyz)) > CONCENTRIC_MM:
            problems.append(Problem(f"the point '{n}' is named twice (points {points[n][0] + 1} and {k + 1}, "
                                    f"{np.linalg.norm(points[n][1] - xyz):.6g} mm apart)", file=str(path)))
    if problems:
        raise InputError(f"{path}: {len(problems)} problem(s) in the nominal points", problems)
    if not points:
        raise InputError(f"{path}: no named points (parts holding one vertex, spheres, or named spherical or "
                         "cylindrical faces) in the STEP file")
    return [(n, xyz) for n, (_, xyz) in points.items()]


def _kind(face) -> str:
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Cylinder, GeomAbs_Sphere

    kind = BRepAdaptor_Surface(face).GetType()
    return {GeomAbs_Sphere: "sphere", GeomAbs_Cylinder: "cylinder"}.get(kind, "other")


def _centre(faces: list) -> Tuple[Optional[np.ndarray], str]:
    """The common centre of spherical faces, or of cylindrical ones the
    point on their common axis midway along what they cover (spheres
    first where a feature has both); None and why where they share none."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepTools import BRepTools

    def xyz(p) -> np.ndarray:
        return np.array([p.X(), p.Y(), p.Z()])

    spheres = [BRepAdaptor_Surface(f).Sphere() for f in faces if _kind(f) == "sphere"]
    if spheres:
        centres = np.array([xyz(s.Location()) for s in spheres])
        if np.max(np.abs(centres - centres[0])) > CONCENTRIC_MM:
            return None, f"its {len(spheres)} spherical faces have no common centre"
        return centres[0], ""
    axis_point, direction, covered = None, None, []
    for f in faces:
        axis = BRepAdaptor_Surface(f).Cylinder().Axis()
        o, d = xyz(axis.Location()), xyz(axis.Direction())
        if axis_point is None:
            axis_point, direction = o, d
        else:
            off = (o - axis_point) - np.dot(o - axis_point, direction) * direction
            if np.linalg.norm(np.cross(d, direction)) > PARALLEL_RAD or np.linalg.norm(off) > CONCENTRIC_MM:
                return None, f"its {len(faces)} cylindrical faces have no common axis"
        u0, u1, v0, v1 = BRepTools.UVBounds_s(f)
        sign = float(np.dot(d, direction))
        base = float(np.dot(o - axis_point, direction))
        covered += [base + sign * v0, base + sign * v1]
    return axis_point + direction * (min(covered) + max(covered)) / 2, ""
