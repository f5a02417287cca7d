"""The units of angles in files, in radians (the core's, stated once in
rust/core/src/conventions.rs): `DEG` for `_deg` columns, `ARCSEC` for
`_arcsec`."""

from . import _core

DEG: float = _core.DEG
ARCSEC: float = _core.ARCSEC
