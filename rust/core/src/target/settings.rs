//! The settings of a laser-target document, declared once (in the
//! document's units: degrees, arc seconds, pixels, mm).

use crate::options::{Range, Spec};

/// The DA-A45 inclinometer's range ([Yang2015]), degrees.
pub const INCLINOMETER_RANGE_DEG: f64 = 15.0;

/// Every setting of a laser-target document.
pub fn specs() -> Vec<Spec> {
    let mut out = declared();
    out.extend(crate::options::reading_specs());
    out
}

fn declared() -> Vec<Spec> {
    use Range::*;
    vec![
        Spec::number(
            "delta_alpha_deg",
            0.0,
            Between(-180.0, 180.0),
            "camera-to-target azimuth offset, degrees (when known)",
        ),
        Spec::bool(
            "calibrate",
            false,
            "estimate delta_alpha (and the prism offset) from the prism readings",
        ),
        Spec::number(
            "s_delta_alpha_deg",
            0.0,
            Between(0.0, 10.0),
            "standard deviation of a known delta_alpha, degrees",
        ),
        Spec::number(
            "s_incl_deg",
            0.005,
            Between(0.0, 10.0),
            "inclinometer standard deviation, degrees (DA-A45: 0.005)",
        ),
        Spec::number(
            "s_spot_px",
            0.1,
            Between(0.0, 1000.0),
            "spot-centre standard deviation, pixels",
        ),
        Spec::number(
            "s_mapping_deg",
            0.0,
            Between(0.0, 10.0),
            "calibration map standard deviation, degrees",
        ),
        Spec::number(
            "s_theta_arcsec",
            1.0,
            Between(0.0, 3600.0),
            "instrument horizontal angle standard deviation, arcsec",
        ),
        Spec::number(
            "s_prism_mm",
            0.01,
            Between(1e-6, 1000.0),
            "prism coordinate standard deviation for the calibration, mm",
        ),
        Spec::number(
            "inclinometer_range_deg",
            INCLINOMETER_RANGE_DEG,
            Between(0.1, 90.0),
            "the inclinometer's range, degrees",
        ),
    ]
}
