//! Renderer settings: the fixed lamp (a directional light plus ambient, Lambert, with
//! shadows), the background, clipping planes and the colour of the spots in RGB frames.
//! Antialiasing is always 4x MSAA.

use nalgebra::Vector3;

use super::RenderError;

/// How frames are rendered. [`RenderSettings::default`] gives a clay part under lamps.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    /// Direction from the surface towards the directional light, world frame (any length).
    pub light_towards_in_world: Vector3<f64>,
    /// Ambient light: the shade of a surface facing away from the lamp (0..=1).
    pub ambient: f64,
    /// Directional light strength: added shade for a surface facing the lamp (0..=1).
    pub diffuse: f64,
    /// Gray (0..=1) of the background where nothing is drawn.
    pub background_gray: f64,
    /// Near clipping plane, mm in front of the camera.
    pub near_mm: f64,
    /// Far clipping plane, mm.
    pub far_mm: f64,
    /// Colour of the spots in RGB frames, each 0..=1 (the gray frame adds `intensity`).
    pub spot_rgb: [f64; 3],
    /// Whether the lamp casts shadows (a 1024 x 1024 shadow map over the closed meshes). Off by
    /// default: on a CPU adapter it doubles the cost of a frame (the tests' 640 x 480 sphere
    /// scene: about 65 against 33 ms of CPU time); turn it on for pictures meant for people.
    /// Off, the shadow lookup is compiled out of the shader (its `SHADOWS` override).
    pub shadows: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            light_towards_in_world: Vector3::new(-0.35, -0.55, 0.76),
            ambient: 0.22,
            diffuse: 0.72,
            background_gray: 0.06,
            near_mm: 50.0,
            far_mm: 20_000.0,
            spot_rgb: [1.0, 0.93, 0.9],
            shadows: false,
        }
    }
}

impl RenderSettings {
    /// Checks the fields.
    pub fn validate(&self) -> Result<(), RenderError> {
        let light = &self.light_towards_in_world;
        if !(light.iter().all(|v| v.is_finite()) && light.norm() > 1e-9) {
            return Err(RenderError::InvalidSettings {
                field: "light_towards_in_world",
                value: format!("{light:?}"),
                accepted: "a finite, non-zero direction",
            });
        }
        for (field, value) in [
            ("ambient", self.ambient),
            ("diffuse", self.diffuse),
            ("background_gray", self.background_gray),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(RenderError::InvalidSettings {
                    field,
                    value: value.to_string(),
                    accepted: "0..=1",
                });
            }
        }
        if !(self.near_mm.is_finite() && self.near_mm > 0.0) {
            return Err(RenderError::InvalidSettings {
                field: "near_mm",
                value: self.near_mm.to_string(),
                accepted: "a finite distance > 0 mm",
            });
        }
        if !(self.far_mm.is_finite() && self.far_mm > self.near_mm) {
            return Err(RenderError::InvalidSettings {
                field: "far_mm",
                value: self.far_mm.to_string(),
                accepted: "a finite distance beyond near_mm",
            });
        }
        if !self.spot_rgb.iter().all(|c| (0.0..=1.0).contains(c)) {
            return Err(RenderError::InvalidSettings {
                field: "spot_rgb",
                value: format!("{:?}", self.spot_rgb),
                accepted: "each channel 0..=1",
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        assert_eq!(RenderSettings::default().validate(), Ok(()));
        let settings = RenderSettings {
            light_towards_in_world: Vector3::zeros(),
            ..RenderSettings::default()
        };
        assert!(
            settings
                .validate()
                .unwrap_err()
                .to_string()
                .starts_with("render setting light_towards_in_world = ")
        );
        let settings = RenderSettings {
            far_mm: 10.0,
            ..RenderSettings::default()
        };
        assert_eq!(
            settings.validate().unwrap_err().to_string(),
            "render setting far_mm = 10 is invalid; accepted: a finite distance beyond near_mm"
        );
        let settings = RenderSettings {
            ambient: 1.2,
            ..RenderSettings::default()
        };
        assert_eq!(
            settings.validate().unwrap_err().to_string(),
            "render setting ambient = 1.2 is invalid; accepted: 0..=1"
        );
    }
}
