"""What a STEP file says about its parts beyond their shapes, written as
ISO 10303-21 entities after those of Open CASCADE's writer (each referring
to its entities by their numbers in the model, which are their instance
names in the file; text, since adding entities through OCP costs
milliseconds each):

- every point part's user-defined attributes (CAx-IF Recommended Practices
  for User Defined Attributes, the general-property form): `role` (the
  point's network role, or its group) and, where the results give them,
  `sx_mm`, `sy_mm`, `sz_mm`: each a PROPERTY_DEFINITION of the part's
  PRODUCT_DEFINITION named by the attribute, its value in a REPRESENTATION
  (a DESCRIPTIVE_REPRESENTATION_ITEM for text, a VALUE_REPRESENTATION_ITEM
  holding a LENGTH_MEASURE in the file's millimetres for a length), and a
  GENERAL_PROPERTY of the attribute's name tied to it by a
  GENERAL_PROPERTY_ASSOCIATION. Open CASCADE reads them as the part's
  metadata (named data), CATIA and NX as its user-defined attributes;
- every frame part's coordinate system (AP242): an AXIS2_PLACEMENT_3D named
  by the frame at the part's origin, in a CONSTRUCTIVE_GEOMETRY_REPRESENTATION
  'supplemental geometry' related to the part's shape representation (the
  CAx-IF practice for supplemental geometry: what NX, CATIA and SolidWorks
  import as a coordinate system); the part's instance places it as the
  frame."""

from __future__ import annotations

from typing import Any, Dict, List, Tuple, Union

from .. import _core

Value = Union[str, float]
#: The name the CAx-IF practice gives supplemental geometry's representation.
SUPPLEMENTAL = "supplemental geometry"


class Entities:
    """The writer's model's entities, in order, found once: each one's
    number (its place in the model, which is its instance name in the file:
    OCP's Number gives 0; pybind11 hands back the wrapper already alive for
    an entity, so the wrappers, kept, tell the entities apart), and every
    part's shape (Open CASCADE's SHAPE_DEFINITION_REPRESENTATIONs): its key
    (the PRODUCT's name before the names replace the keys), its
    PRODUCT_DEFINITION and its SHAPE_REPRESENTATION."""

    def __init__(self, model):
        from OCP.StepShape import StepShape_ShapeDefinitionRepresentation

        self.all = [model.Value(i) for i in range(1, model.NbEntities() + 1)]
        self._numbers = {id(e): i for i, e in enumerate(self.all, start=1)}
        self.parts: List[Tuple[str, Any, Any]] = []
        for entity in self.all:
            if isinstance(entity, StepShape_ShapeDefinitionRepresentation):
                definition = entity.Definition().PropertyDefinition().Definition().ProductDefinition()
                self.parts.append((definition.Formation().OfProduct().Name().ToCString(), definition,
                                   entity.UsedRepresentation()))

    def number(self, entity) -> int:
        return self._numbers[id(entity)]


class Properties:
    """The entities to add, gathered from the model by the parts' keys
    (before the names replace them), then written after the model's."""

    def __init__(self, attributes: Dict[str, List[Tuple[str, Value]]], frames: Dict[str, str],
                 coordinate_systems: bool):
        #: a point part's attributes, (name, value) pairs, names plain ASCII
        self.attributes = attributes
        #: a frame part's name, as a STEP string
        self.frames = frames if coordinate_systems else {}
        #: (product definition, context, attributes) and (shape, context, name): entity numbers
        self.parts: List[Tuple[int, int, List[Tuple[str, Value]]]] = []
        self.systems: List[Tuple[int, int, str]] = []

    def gather(self, entities: Entities) -> None:
        for key, definition, shape in entities.parts:
            context = entities.number(shape.ContextOfItems())
            if key in self.attributes:
                self.parts.append((entities.number(definition), context, self.attributes[key]))
            if key in self.frames:
                self.systems.append((entities.number(shape), context, self.frames[key]))

    def entities(self, first: int) -> List[str]:
        """The entities' lines, numbered from `first`."""
        lines: List[str] = []

        def new(text: str) -> str:
            lines.append(f"#{first + len(lines)}={text};")
            return f"#{first + len(lines) - 1}"

        for definition, context, attributes in self.parts:
            for name, value in attributes:
                general = new(f"GENERAL_PROPERTY('{name}','{name}',$)")
                prop = new(f"PROPERTY_DEFINITION('{name}','',#{definition})")
                new(f"GENERAL_PROPERTY_ASSOCIATION('{name}','',{general},{prop})")
                item = new(f"DESCRIPTIVE_REPRESENTATION_ITEM('{name}','{quoted(value)}')" if isinstance(value, str)
                           else f"VALUE_REPRESENTATION_ITEM('{name}',LENGTH_MEASURE({real(value)}))")
                representation = new(f"REPRESENTATION('',({item}),#{context})")
                new(f"PROPERTY_DEFINITION_REPRESENTATION({prop},{representation})")
        for shape, context, name in self.systems:
            origin = new("CARTESIAN_POINT('',(0.,0.,0.))")
            z, x = new("DIRECTION('',(0.,0.,1.))"), new("DIRECTION('',(1.,0.,0.))")
            placement = new(f"AXIS2_PLACEMENT_3D('{quoted(name)}',{origin},{z},{x})")
            supplemental = new(f"CONSTRUCTIVE_GEOMETRY_REPRESENTATION('{SUPPLEMENTAL}',({placement}),#{context})")
            new(f"CONSTRUCTIVE_GEOMETRY_REPRESENTATION_RELATIONSHIP('{SUPPLEMENTAL}','',#{shape},{supplemental})")
        return lines


def quoted(text: str) -> str:
    """Text already in ISO 10303-21's characters, apostrophes doubled."""
    return text.replace("'", "''")


def real(x: float) -> str:
    """`x` as an ISO 10303-21 real to the last bit: the shortest decimal
    that reads back as the same double, with the decimal point and the
    upper-case exponent the standard asks for (metronet-io's step::real,
    which the light STEP's ellipsoids are written with too)."""
    return _core.step_real(x)


def insert(step: bytes, lines: List[str]) -> bytes:
    """The STEP text with `lines` at the end of its DATA section."""
    if not lines:
        return step
    end = step.rindex(b"ENDSEC;")
    return step[:end] + ("\n".join(lines) + "\n").encode("ascii") + step[end:]
