//! Mapping a CAD path onto a surface model: the `naive`, `paper` (eq 7, 8, 9) and `balanced`
//! strategies, and tool poses along the mapped path.
