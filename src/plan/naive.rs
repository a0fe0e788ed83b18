//! The naive mapping (the earlier method, paper ref. [3]): each CAD segment traced once as a
//! geodesic of its length, turning by its angle at each vertex. On a non-developable surface
//! it does not close (DESIGN section 5: 1.305 mm for the 30 mm square on a 120 mm sphere).

use super::chain::{cad_legs, trace_chain};
use super::measure::assemble;
use super::{MappedPath, PlanError, PlanSettings, Strategy};
use crate::cad::CadPath;
use crate::geodesic::SurfaceWalker;

pub(crate) fn map<W: SurfaceWalker + ?Sized>(
    walker: &W,
    reference: &W::State,
    cad: &CadPath,
    settings: &PlanSettings,
) -> Result<MappedPath, PlanError> {
    let sides = trace_chain(
        walker,
        reference,
        &cad_legs(cad),
        Some(settings.point_spacing_mm),
        "trace",
        1,
    )?;
    assemble(walker, Strategy::Naive, cad, reference, &sides, None)
}
