"""Nominal points from a CAD file: the named points of a STEP file, for a
transformation's source (`metronet transform MEASURED --nominal part.step`).
A named point is a part holding exactly one vertex (metronet's STEP writes
every point so, and CAD systems export point features so); its name is its
instance's (else its part's), its position the vertex carried by the
placements down the assembly. Needs the `cad` extra (Open CASCADE)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Tuple

import numpy as np

from ..errors import InputError, Problem, require_extra


def read_points(path: Path) -> List[Tuple[str, np.ndarray]]:
    """The named points of the STEP file `path`, in the file's order, as
    (name, xyz mm); a name given twice, or a file without any, refused."""
    require_extra("cadquery", "nominal points from STEP")
    from OCP.BRep import BRep_Tool
    from OCP.IFSelect import IFSelect_ReturnStatus
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDataStd import TDataStd_Name
    from OCP.TDF import TDF_Label, TDF_LabelSequence
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopAbs import TopAbs_VERTEX
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    doc = TDocStd_Document(TCollection_ExtendedString("XmlXCAF"))
    reader = STEPCAFControl_Reader()
    reader.SetNameMode(True)
    if reader.ReadFile(str(path)) != IFSelect_ReturnStatus.IFSelect_RetDone or not reader.Transfer(doc):
        raise InputError(f"{path}: not a STEP file Open CASCADE can read")
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())

    def name(label) -> str:
        attr = TDataStd_Name()
        return attr.Get().ToExtString() if label.FindAttribute(TDataStd_Name.GetID_s(), attr) else ""

    found: List[Tuple[str, np.ndarray]] = []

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
        vertices = []
        explorer = TopExp_Explorer(tool.GetShape_s(label), TopAbs_VERTEX)
        while explorer.More() and len(vertices) < 2:
            vertices.append(BRep_Tool.Pnt_s(TopoDS.Vertex_s(explorer.Current())))
            explorer.Next()
        label_name = instance or name(label)
        if len(vertices) == 1 and label_name:
            p = vertices[0].Transformed(placement)
            found.append((label_name, np.array([p.X(), p.Y(), p.Z()])))

    from OCP.gp import gp_Trsf

    roots = TDF_LabelSequence()
    tool.GetFreeShapes(roots)
    for i in range(1, roots.Length() + 1):
        walk(roots.Value(i), name(roots.Value(i)), gp_Trsf())
    if not found:
        raise InputError(f"{path}: no named points (parts holding one vertex) in the STEP file")
    seen: dict = {}
    problems = []
    for k, (n, _) in enumerate(found):
        if n in seen:
            problems.append(Problem(f"the point '{n}' is named twice (points {seen[n] + 1} and {k + 1})",
                                    file=str(path)))
        seen.setdefault(n, k)
    if problems:
        raise InputError(f"{path}: {len(problems)} problem(s) in the nominal points", problems)
    return found
