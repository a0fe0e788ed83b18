//! The Cell trait (DESIGN section 7): what the planner may ask of a cell, real or simulated.
