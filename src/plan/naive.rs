//! The naive mapping (the earlier method, paper ref. [3]): each CAD segment traced once as a
//! geodesic of its length, turning by its angle at each vertex. On a non-developable surface
//! it does not close (DESIGN section 5: 1.305 mm for the 30 mm square on a 120 mm sphere).

use super::chain::{cad_legs, trace_chain};
use super::measure::assemble;
use super::{MappedPath, PlanError, PlanSettings, Strategy};
use crate::cad::CadPath;
use crate::geodesic::GeodesicState;
use crate::surface::SurfaceModel;

pub(crate) fn map(
    surface: &(impl SurfaceModel + ?Sized),
    reference: &GeodesicState,
    cad: &CadPath,
    settings: &PlanSettings,
) -> Result<MappedPath, PlanError> {
    let sides = trace_chain(
        surface,
        reference,
        &cad_legs(cad),
        &settings.integrator,
        Some(settings.point_spacing_mm),
        "trace",
        1,
    )?;
    assemble(surface, Strategy::Naive, cad, reference, &sides, None)
}
