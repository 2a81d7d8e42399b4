//! bempd — dynamic crack propagation in 2D elastic bodies by coupling a
//! meshfree boundary element method with bond-based peridynamics
//! (Yang & Liu, CMAME 2022).
//!
//! The pipeline (STYLE.md): `Case::from_toml_file → Model::build →
//! System::assemble → Simulation::new(..).run(..)`, with outputs written by
//! [`output`].

pub mod analysis;
pub mod assembly;
pub mod bem;
pub mod case;
pub mod cli;
pub mod compare;
mod cpu;
pub mod crack;
pub mod error;
pub mod geometry;
pub mod integrate;
pub mod linsolve;
pub mod material;
pub mod model;
pub mod output;
pub mod pd;
pub mod probe;
pub mod reference;
pub mod regress;
pub mod run;
pub mod simulation;
pub mod timefn;
