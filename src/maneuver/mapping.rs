//! Mapping (paper section IV, eq 4, 7, 8, 9): the CAD path traced on the fitted surface from the
//! selected start and reference direction, with the settings' strategy.

use crate::plan::{MappedPath, map_path_in_base};
use crate::surface::SurfaceModel;
use crate::vision::StartSelection;

use super::ManeuverError;
use super::settings::ManeuverSettings;

/// Map the settings' CAD path with its strategy.
pub fn map<S: SurfaceModel + ?Sized>(
    surface: &S,
    start: &StartSelection,
    settings: &ManeuverSettings,
) -> Result<MappedPath, ManeuverError> {
    map_path_in_base(
        surface,
        &start.start_in_base,
        &start.direction_in_base,
        &settings.cad,
        settings.strategy,
        &settings.plan,
    )
    .map_err(|source| ManeuverError::Plan {
        strategy: settings.strategy,
        source,
    })
}
