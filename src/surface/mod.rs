//! The surface (thesis 4.2; DESIGN.md stage 4): a watertight triangle mesh
//! of the carved occupancy.
