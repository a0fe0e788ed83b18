//! Laser spots as the renderer draws them: a 3D Gaussian blob of light centred on the hit,
//! seen on the visible surface.
//!
//! A spot adds `intensity * exp(-|p - c|^2 / (2 sigma^2))` (in units of full white) at every
//! visible surface point p, c being the hit: on the surface it is a round Gaussian of sigma
//! `sigma_mm` (the footprint of a laser hitting about head-on), foreshortened in the image as
//! a real spot is. The spot pass draws one screen-aligned quad per spot around its image and
//! rebuilds the surface point seen through each pixel centre from a depth prepass (one sample
//! per pixel centre); the pixel gets the blob's value there. So a spot is visible exactly
//! where the camera sees the hit: a hit behind the part, or behind the tool, adds nothing,
//! with no depth tolerance to tune. The Gaussian is sampled at pixel centres: the
//! intensity-weighted centroid is unbiased for spots of sigma >= about 0.7 px in the image.

use nalgebra::Point3;

use super::RenderError;

/// One laser spot.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserSpot {
    /// The hit point on the surface, world frame, mm.
    pub centre_in_world_mm: Point3<f64>,
    /// Gaussian sigma of the spot's brightness profile, mm (the 1/e^2 radius is 2 sigma).
    pub sigma_mm: f64,
    /// Peak brightness added, in units of full white (1 adds 255 gray levels at the peak of a
    /// well-resolved spot; the sum saturates at 255).
    pub intensity: f64,
}

impl LaserSpot {
    /// A spot given its 1/e^2 radius (the usual laser datasheet figure): sigma = radius / 2.
    pub fn from_one_over_e2_radius(
        centre_in_world_mm: Point3<f64>,
        radius_mm: f64,
        intensity: f64,
    ) -> Self {
        Self {
            centre_in_world_mm,
            sigma_mm: 0.5 * radius_mm,
            intensity,
        }
    }

    /// Checks the fields; `index` is the spot's position in its list, for the message.
    pub fn validate(&self, index: usize) -> Result<(), RenderError> {
        if !self.centre_in_world_mm.iter().all(|v| v.is_finite()) {
            return Err(RenderError::InvalidSpot {
                index,
                field: "centre_in_world_mm",
                value: format!("{}", self.centre_in_world_mm),
                accepted: "finite coordinates",
            });
        }
        if !(self.sigma_mm.is_finite() && self.sigma_mm > 0.0) {
            return Err(RenderError::InvalidSpot {
                index,
                field: "sigma_mm",
                value: format!("{}", self.sigma_mm),
                accepted: "a finite sigma > 0 mm",
            });
        }
        if !(self.intensity.is_finite() && self.intensity >= 0.0) {
            return Err(RenderError::InvalidSpot {
                index,
                field: "intensity",
                value: format!("{}", self.intensity),
                accepted: "a finite value >= 0",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_over_e2_radius_is_two_sigma() {
        let spot = LaserSpot::from_one_over_e2_radius(Point3::origin(), 3.0, 1.0);
        assert_eq!(spot.sigma_mm, 1.5);
        // At r = 2 sigma the Gaussian is exp(-2) = 1/e^2 of its peak.
        let r = 3.0_f64;
        let ratio = (-r * r / (2.0 * spot.sigma_mm * spot.sigma_mm)).exp();
        assert!((ratio - (-2.0_f64).exp()).abs() < 1e-15);
    }

    #[test]
    fn bad_spots_are_refused_with_index_field_and_value() {
        let spot = LaserSpot {
            centre_in_world_mm: Point3::origin(),
            sigma_mm: 0.0,
            intensity: 1.0,
        };
        assert_eq!(
            spot.validate(7).unwrap_err().to_string(),
            "laser spot 7 sigma_mm = 0 is invalid; accepted: a finite sigma > 0 mm"
        );
        let spot = LaserSpot {
            centre_in_world_mm: Point3::new(0.0, f64::INFINITY, 0.0),
            sigma_mm: 1.0,
            intensity: 1.0,
        };
        assert!(
            spot.validate(0)
                .unwrap_err()
                .to_string()
                .contains("centre_in_world_mm")
        );
        let spot = LaserSpot {
            centre_in_world_mm: Point3::origin(),
            sigma_mm: 1.0,
            intensity: -0.5,
        };
        assert_eq!(
            spot.validate(2).unwrap_err().to_string(),
            "laser spot 2 intensity = -0.5 is invalid; accepted: a finite value >= 0"
        );
    }
}
