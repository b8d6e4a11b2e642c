//! The bus subcommands of the `synth` binary: their arguments and what they print. The work is
//! done by the library modules they call.

pub mod replay;
pub mod scenario;
pub mod turbine;
