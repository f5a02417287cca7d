//! Whether a source point set can determine a model, and if not which motion
//! it leaves free.

use super::Model;
use crate::{Error, Result};
use nalgebra::{Matrix3, Vector3};

/// Points whose extent across their principal axes falls below this fraction
/// of their largest extent are taken as collinear or coplanar: 1e-6 of 10 m is
/// 10 um, below the noise of any instrument this serves, so such a set
/// determines nothing along that axis.
pub const DEGENERACY_RATIO: f64 = 1e-6;

fn fmt_axis(v: &Vector3<f64>) -> String {
    let v = if v
        .iter()
        .fold(0.0, |a: f64, b| if b.abs() > a.abs() { *b } else { a })
        < 0.0
    {
        -v
    } else {
        *v
    };
    // Round first so that a tiny negative component does not print as -0.0000.
    let r = v.map(|c| (c * 1e4).round() / 1e4 + 0.0);
    format!("[{:.4}, {:.4}, {:.4}]", r.x, r.y, r.z)
}

/// The extents of points about their centroid along their principal axes,
/// largest first: the square roots of the scatter matrix's eigenvalues.
pub(crate) fn extents(points: &[Vector3<f64>]) -> [f64; 3] {
    let mean = points.iter().sum::<Vector3<f64>>() / points.len().max(1) as f64;
    let scatter: Matrix3<f64> = points
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum();
    let mut ev = scatter.symmetric_eigenvalues().map(|v| v.max(0.0).sqrt());
    ev.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    [ev[0], ev[1], ev[2]]
}

/// Check the point count and the spread of centred source points for `model`.
pub(crate) fn check(model: Model, centred: &[Vector3<f64>]) -> Result<()> {
    let needed = model.min_points();
    if centred.len() < needed {
        return Err(Error::TooFewPoints {
            model: model.as_str(),
            needed,
            given: centred.len(),
        });
    }
    // Eigenvalues alone on the common path; the axes only to name a defect.
    let values = extents(centred);
    let coincident = values[0] <= f64::EPSILON * 1e3;
    let collinear = values[1] < DEGENERACY_RATIO * values[0];
    let coplanar = model == Model::Affine && values[2] < DEGENERACY_RATIO * values[0];
    if !(coincident || collinear || coplanar) {
        return Ok(());
    }
    let scatter: Matrix3<f64> = centred.iter().map(|x| x * x.transpose()).sum();
    let eig = scatter.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|a, b| eig.eigenvalues[*b].total_cmp(&eig.eigenvalues[*a]));
    let axis = |k: usize| eig.eigenvectors.column(order[k]).into_owned();
    let free = if coincident {
        vec![match model {
            Model::Rigid => "rotation about x, y and z (all points coincide)".to_string(),
            Model::Similarity => {
                "rotation about x, y and z, and scale (all points coincide)".to_string()
            }
            Model::Affine => "all nine matrix terms (all points coincide)".to_string(),
        }]
    } else if collinear {
        vec![match model {
            Model::Rigid | Model::Similarity => format!(
                "rotation about the line of the points (collinear, direction {})",
                fmt_axis(&axis(0))
            ),
            Model::Affine => format!(
                "the matrix terms across the line of the points (collinear, direction {})",
                fmt_axis(&axis(0))
            ),
        }]
    } else {
        vec![format!(
            "the matrix column along the plane normal (coplanar points, normal {}): an affine map needs points off one plane",
            fmt_axis(&axis(2))
        )]
    };
    Err(Error::DatumDefect { free_motions: free })
}
