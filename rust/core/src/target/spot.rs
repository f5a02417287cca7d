//! The laser spot's centre in a camera frame: background removed, pixels
//! above a threshold weighted by their intensity ([Yang2015]: 0.1 pixel when
//! the spot covers 10 or more pixels). A spot that is saturated, touches the
//! frame's edge (clipped) or is too small is refused with the reason.

/// Why a frame gave no usable spot.
#[derive(Clone, Debug, PartialEq)]
pub enum SpotRefusal {
    /// The frame has no pixels.
    Empty,
    NoSpot,
    TooSmall {
        pixels: usize,
        needed: usize,
    },
    Saturated {
        pixels: usize,
    },
    Clipped,
}

impl std::fmt::Display for SpotRefusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SpotRefusal::Empty => write!(f, "the frame has no pixels"),
            SpotRefusal::NoSpot => write!(f, "no spot above the background"),
            SpotRefusal::TooSmall { pixels, needed } => {
                write!(
                    f,
                    "the spot covers {pixels} pixels; at least {needed} are needed for 0.1 pixel"
                )
            }
            SpotRefusal::Saturated { pixels } => {
                write!(f, "the spot is saturated ({pixels} pixels at full scale)")
            }
            SpotRefusal::Clipped => write!(f, "the spot touches the edge of the frame (clipped)"),
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct SpotSettings {
    /// Pixels above background + `threshold_sigmas` x noise belong to the spot.
    pub threshold_sigmas: f64,
    /// The sensor's full scale; pixels at or above it are saturated.
    pub saturation: f64,
    pub min_pixels: usize,
}

impl Default for SpotSettings {
    fn default() -> Self {
        SpotSettings {
            threshold_sigmas: 6.0,
            saturation: f64::INFINITY,
            min_pixels: 10,
        }
    }
}

/// [`centroid`], a refusal as the error of the input `camera frame`.
pub fn centre(frame: &[f64], width: usize, settings: &SpotSettings) -> crate::Result<(f64, f64)> {
    centroid(frame, width, settings).map_err(|r| crate::Error::InvalidInput {
        problems: vec![crate::InputProblem::of("camera frame", None, r.to_string())],
    })
}

/// The spot's centre (x, y) in pixels (x along a row, pixel centres at
/// integers) of a row-major frame `width` pixels wide.
pub fn centroid(
    frame: &[f64],
    width: usize,
    settings: &SpotSettings,
) -> Result<(f64, f64), SpotRefusal> {
    if frame.is_empty() || width == 0 {
        return Err(SpotRefusal::Empty);
    }
    let height = frame.len() / width;
    // Background and noise from the median and the median absolute deviation,
    // robust to the spot itself.
    let mut sorted = frame.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let mut dev: Vec<f64> = frame.iter().map(|v| (v - median).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let noise = (1.4826 * dev[dev.len() / 2]).max(f64::EPSILON * median.abs().max(1.0));
    let threshold = median + settings.threshold_sigmas * noise;
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    let (mut count, mut saturated, mut clipped) = (0, 0, false);
    for (k, v) in frame.iter().enumerate() {
        if *v <= threshold {
            continue;
        }
        let (x, y) = ((k % width) as f64, (k / width) as f64);
        count += 1;
        if *v >= settings.saturation {
            saturated += 1;
        }
        if k % width == 0 || k % width == width - 1 || k / width == 0 || k / width == height - 1 {
            clipped = true;
        }
        let w = v - median;
        sw += w;
        sx += w * x;
        sy += w * y;
    }
    if count == 0 {
        return Err(SpotRefusal::NoSpot);
    }
    if saturated > 0 {
        return Err(SpotRefusal::Saturated { pixels: saturated });
    }
    if clipped {
        return Err(SpotRefusal::Clipped);
    }
    if count < settings.min_pixels {
        return Err(SpotRefusal::TooSmall {
            pixels: count,
            needed: settings.min_pixels,
        });
    }
    Ok((sx / sw, sy / sw))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{rngs::StdRng, Rng, SeedableRng};
    use rand_distr::StandardNormal;

    fn gaussian_frame(cx: f64, cy: f64, sigma: f64, peak: f64, noise: f64, seed: u64) -> Vec<f64> {
        let mut rng = StdRng::seed_from_u64(seed);
        let (w, h) = (64, 48);
        (0..w * h)
            .map(|k| {
                let (x, y) = ((k % w) as f64, (k / w) as f64);
                100.0
                    + peak * (-((x - cx).powi(2) + (y - cy).powi(2)) / (2.0 * sigma * sigma)).exp()
                    + noise * rng.sample::<f64, _>(StandardNormal)
            })
            .collect()
    }

    #[test]
    fn gaussian_spots_of_ten_pixels_or_more_within_a_tenth_of_a_pixel() {
        // [Yang2015]: 0.1 pixel when the spot covers 10 or more pixels.
        let mut worst = 0.0_f64;
        for seed in 0..50 {
            let (cx, cy) = (20.0 + seed as f64 * 0.37, 15.0 + seed as f64 * 0.29);
            let frame = gaussian_frame(cx, cy, 1.5, 2000.0, 10.0, seed);
            let (x, y) = centroid(&frame, 64, &SpotSettings::default()).unwrap();
            worst = worst.max((x - cx).abs()).max((y - cy).abs());
        }
        assert!(worst < 0.1, "{worst} px");
    }

    #[test]
    fn bad_spots_are_refused_with_the_reason() {
        let s = SpotSettings {
            saturation: 1500.0,
            ..Default::default()
        };
        assert!(matches!(
            centroid(&gaussian_frame(30.0, 20.0, 1.5, 2000.0, 10.0, 1), 64, &s),
            Err(SpotRefusal::Saturated { .. })
        ));
        assert_eq!(
            centroid(
                &gaussian_frame(0.5, 20.0, 1.5, 2000.0, 10.0, 1),
                64,
                &SpotSettings::default()
            ),
            Err(SpotRefusal::Clipped)
        );
        assert!(matches!(
            centroid(
                &gaussian_frame(30.0, 20.0, 0.4, 2000.0, 10.0, 1),
                64,
                &SpotSettings::default()
            ),
            Err(SpotRefusal::TooSmall { .. })
        ));
        assert_eq!(
            centroid(
                &gaussian_frame(30.0, 20.0, 1.5, 0.0, 10.0, 1),
                64,
                &SpotSettings {
                    threshold_sigmas: 8.0,
                    ..Default::default()
                }
            ),
            Err(SpotRefusal::NoSpot)
        );
    }
}
