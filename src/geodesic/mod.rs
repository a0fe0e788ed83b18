//! Geodesics on a [`crate::surface::SurfaceModel`]: the arc-length equations of DESIGN
//! section 5, eq 4 in the paper's dy/dx form, integrators, and shooting.
