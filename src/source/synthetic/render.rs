//! See the module list in `synthetic/mod.rs`.
