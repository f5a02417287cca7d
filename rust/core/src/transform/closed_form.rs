//! Closed-form starting values with a scalar weight per point: the weighted
//! Horn / Umeyama solution (Umeyama 1991, IEEE PAMI 13(4)) for rigid and
//! similarity, and linear least squares for affine.

use nalgebra::{Matrix3, Vector3};

/// Weighted centroids and the cross- and auto-scatter about them.
struct Moments {
    mean_source: Vector3<f64>,
    mean_target: Vector3<f64>,
    /// sum w (X - mX)(x - mx)^T / sum w
    cross: Matrix3<f64>,
    /// sum w (x - mx)(x - mx)^T / sum w
    source: Matrix3<f64>,
}

fn moments(source: &[Vector3<f64>], target: &[Vector3<f64>], weights: &[f64]) -> Moments {
    let total: f64 = weights.iter().sum();
    let mean = |p: &[Vector3<f64>]| {
        p.iter()
            .zip(weights)
            .map(|(x, w)| x * *w)
            .sum::<Vector3<f64>>()
            / total
    };
    let (ms, mt) = (mean(source), mean(target));
    let mut cross = Matrix3::zeros();
    let mut auto = Matrix3::zeros();
    for ((x, y), w) in source.iter().zip(target).zip(weights) {
        let (dx, dy) = (x - ms, y - mt);
        cross += *w * dy * dx.transpose();
        auto += *w * dx * dx.transpose();
    }
    Moments {
        mean_source: ms,
        mean_target: mt,
        cross: cross / total,
        source: auto / total,
    }
}

/// Rotation, scale and translation of `target = s R source + t`; with
/// `fit_scale = false` the scale is held at 1 (Horn's rigid fit).
pub(crate) fn umeyama(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: &[f64],
    fit_scale: bool,
) -> (Matrix3<f64>, f64, Vector3<f64>) {
    let m = moments(source, target, weights);
    let svd = m.cross.svd(true, true);
    let (u, v_t) = (svd.u.unwrap(), svd.v_t.unwrap());
    // Umeyama eq. (39)-(43): guard against a reflection.
    let sign = (u.determinant() * v_t.determinant()).signum();
    let d = Vector3::new(1.0, 1.0, sign);
    let rotation = u * Matrix3::from_diagonal(&d) * v_t;
    let scale = if fit_scale {
        svd.singular_values.dot(&d) / m.source.trace()
    } else {
        1.0
    };
    let translation = m.mean_target - scale * rotation * m.mean_source;
    (rotation, scale, translation)
}

/// `target = S source + t` by weighted linear least squares.
/// Returns `None` when the source scatter is singular (coplanar points).
pub(crate) fn affine(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: &[f64],
) -> crate::Result<(Matrix3<f64>, Vector3<f64>)> {
    let m = moments(source, target, weights);
    // Each row of S with its translation has the 4x4 normal matrix of
    // [x 1]: rank (rank of the source moments + 1), three rows alike.
    let inverse = m.source.try_inverse().ok_or_else(|| {
        let moments = nalgebra::DMatrix::from_column_slice(3, 3, m.source.as_slice());
        crate::Error::SingularNormalMatrix {
            rank: 3 * (super::adjust::rank(&moments) + 1),
            n: 12,
        }
    })?;
    let matrix = m.cross * inverse;
    Ok((matrix, m.mean_target - matrix * m.mean_source))
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    /// Coplanar points leave the affine matrix's column along the normal
    /// free: each row of S with its translation has rank 3 of 4, the whole
    /// normal matrix 9 of 12.
    #[test]
    fn coplanar_points_give_the_computed_rank() {
        let pts: Vec<Vector3<f64>> = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0), (0.5, 0.3)]
            .iter()
            .map(|(x, y)| Vector3::new(*x, *y, 0.0) * 1000.0)
            .collect();
        let centred: Vec<Vector3<f64>> = {
            let c = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
            pts.iter().map(|p| p - c).collect()
        };
        let e = super::affine(&centred, &centred, &vec![1.0; pts.len()]).unwrap_err();
        assert_eq!(e, crate::Error::SingularNormalMatrix { rank: 9, n: 12 });
    }
}
