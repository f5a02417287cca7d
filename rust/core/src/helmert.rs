//! Seven-parameter Helmert transformations and their conversion to and from a
//! similarity `X' = s R X + t` (conventions in [`crate::conventions`]).
//!
//! The formulas are PROJ's `helmert.cpp` and IOGP Guidance Note 7-2's:
//! position vector (EPSG 9606) `R = Rx(rx) Ry(ry) Rz(rz)`, small-angle
//! `[[1,-rz,ry],[rz,1,-rx],[-ry,rx,1]]`; coordinate frame (EPSG 9607) the
//! transpose of the same matrix. Scale `s = 1 + ds_ppm 1e-6`.

use crate::conventions::HelmertConvention;
use nalgebra::{Matrix3, Vector3};

/// Seven Helmert parameters, in the given sign convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Helmert {
    /// Translation, in the length unit of the coordinates.
    pub translation: Vector3<f64>,
    /// rx, ry, rz in radians.
    pub rotation_rad: Vector3<f64>,
    /// Scale difference in parts per million.
    pub ds_ppm: f64,
    pub convention: HelmertConvention,
    /// true: the exact rotation matrix; false: the small-angle matrix of EPSG
    /// 9606/9607 (not orthonormal).
    pub exact: bool,
}

/// A similarity `X' = scale * matrix * X + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    pub scale: f64,
    pub matrix: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Similarity {
    pub fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.scale * self.matrix * x + self.translation
    }
}

impl Helmert {
    /// The rotation matrix `R` of `X' = T + s R X`. Position vector:
    /// `Rx(rx) Ry(ry) Rz(rz)` (small-angle `[[1,-rz,ry],[rz,1,-rx],[-ry,rx,1]]`);
    /// coordinate frame: the transpose of the same matrix of the same angles
    /// (PROJ helmert.cpp). Transposing equals negating the angles only to
    /// first order, so the exact forms differ at second order.
    fn rotation_matrix(&self) -> Matrix3<f64> {
        let r = self.rotation_rad;
        if self.exact {
            return self.convention.rotation(&r);
        }
        let m = Matrix3::new(1.0, -r.z, r.y, r.z, 1.0, -r.x, -r.y, r.x, 1.0);
        match self.convention {
            HelmertConvention::PositionVector => m,
            HelmertConvention::CoordinateFrame => m.transpose(),
        }
    }

    /// Helmert parameters to the similarity they define.
    pub fn forward(&self) -> Similarity {
        Similarity {
            scale: 1.0 + self.ds_ppm * 1e-6,
            matrix: self.rotation_matrix(),
            translation: self.translation,
        }
    }

    /// A similarity with an orthonormal `matrix` to Helmert parameters.
    ///
    /// Exact: the angles of `R = Rx(rx) Ry(ry) Rz(rz)`, so that `forward`
    /// reproduces the matrix. Small-angle: the antisymmetric part of `R`,
    /// as EPSG 9606 linearises it (exact to first order in the angles).
    pub fn inverse(sim: &Similarity, convention: HelmertConvention, exact: bool) -> Helmert {
        let m = match convention {
            HelmertConvention::PositionVector => sim.matrix,
            HelmertConvention::CoordinateFrame => sim.matrix.transpose(),
        };
        let rotation_rad = if exact {
            Vector3::new(
                (-m[(1, 2)]).atan2(m[(2, 2)]),
                m[(0, 2)].clamp(-1.0, 1.0).asin(),
                (-m[(0, 1)]).atan2(m[(0, 0)]),
            )
        } else {
            0.5 * Vector3::new(
                m[(2, 1)] - m[(1, 2)],
                m[(0, 2)] - m[(2, 0)],
                m[(1, 0)] - m[(0, 1)],
            )
        };
        Helmert {
            translation: sim.translation,
            rotation_rad,
            ds_ppm: (sim.scale - 1.0) * 1e6,
            convention,
            exact,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use HelmertConvention::*;

    const ARCSEC: f64 = std::f64::consts::PI / (180.0 * 3600.0);

    fn helmert(t: [f64; 3], r_arcsec: [f64; 3], ds_ppm: f64, c: HelmertConvention) -> Helmert {
        Helmert {
            translation: Vector3::from(t),
            rotation_rad: Vector3::from(r_arcsec) * ARCSEC,
            ds_ppm,
            convention: c,
            exact: false,
        }
    }

    #[test]
    fn iogp_position_vector_and_coordinate_frame_examples() {
        // IOGP GN 7-2, EPSG 9606/9607 (datasets/iogp_gn7-2_helmert_examples.json):
        // WGS 72 -> WGS 84; published 3657660.78, 255778.43, 5201387.75 (0.01 m),
        // exact evaluation 3657660.7741, 255778.43, 5201387.7491.
        let x = Vector3::new(3657660.66, 255768.55, 5201382.11);
        let recomputed = Vector3::new(3657660.7741, 255778.43, 5201387.7491);
        let pv = helmert([0.0, 0.0, 4.5], [0.0, 0.0, 0.554], 0.219, PositionVector);
        let cf = helmert([0.0, 0.0, 4.5], [0.0, 0.0, -0.554], 0.219, CoordinateFrame);
        for h in [pv, cf] {
            let y = h.forward().apply(&x);
            assert!(
                (y - Vector3::new(3657660.78, 255778.43, 5201387.75))
                    .abs()
                    .max()
                    < 0.01
            );
            assert!((y - recomputed).abs().max() < 1e-4);
        }
        // The same numbers under the wrong convention give another point
        // (the JSON's acceptance note: X=3657662.1480, Y=255758.7820).
        let wrong = helmert([0.0, 0.0, 4.5], [0.0, 0.0, -0.554], 0.219, PositionVector);
        let y = wrong.forward().apply(&x);
        assert!((y.x - 3657662.1480).abs() < 1e-3 && (y.y - 255758.7820).abs() < 1e-3);
    }

    #[test]
    fn exact_coordinate_frame_is_the_transpose_of_the_same_angles() {
        // PROJ test/gie/more_builtins.gie, ED50 -> ETRS89 (KMStrans2), exact
        // coordinate frame; PROJ's tolerance 1e-6 m.
        let h = Helmert {
            exact: true,
            ..helmert(
                [-81.0703, -89.3603, -115.7526],
                [-0.48488, -0.02436, -0.41321],
                -0.540645,
                CoordinateFrame,
            )
        };
        let y = h
            .forward()
            .apply(&Vector3::new(3494994.3012, 1056601.9725, 5212382.1666));
        assert!(
            (y - Vector3::new(3494909.84026368, 1056506.78938633, 5212265.66699761))
                .abs()
                .max()
                < 1e-6
        );
    }

    #[test]
    fn exact_inverse_round_trips() {
        for c in [PositionVector, CoordinateFrame] {
            let h = Helmert {
                translation: Vector3::new(1.0, -2.0, 3.0),
                rotation_rad: Vector3::new(0.3, -0.2, 2.5),
                ds_ppm: 12.5,
                convention: c,
                exact: true,
            };
            let back = Helmert::inverse(&h.forward(), c, true);
            assert!((back.rotation_rad - h.rotation_rad).abs().max() < 1e-14);
            assert!((back.ds_ppm - h.ds_ppm).abs() < 1e-8);
            assert_eq!(back.translation, h.translation);
        }
    }

    #[test]
    fn small_angle_inverse_is_first_order() {
        let h = Helmert {
            translation: Vector3::zeros(),
            rotation_rad: Vector3::new(2e-6, -1e-6, 3e-6),
            ds_ppm: 0.0,
            convention: CoordinateFrame,
            exact: true,
        };
        let back = Helmert::inverse(&h.forward(), CoordinateFrame, false);
        // Second-order error: angle^2 ~ 1e-11 rad.
        assert!((back.rotation_rad - h.rotation_rad).abs().max() < 1e-11);
    }
}
