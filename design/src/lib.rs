//! Offline observer design for the fault-monitoring daemon.
//!
//! Observer gains are designed by solving linear matrix inequalities (LMIs), i.e.
//! semidefinite programs, with the [clarabel](https://clarabel.org) interior-point solver.
//! This crate is the offline design path; it links the system LAPACK/BLAS (see `build.rs`)
//! and must not be a dependency of the daemon.
//!
//! * [`sdp`]: the LMI infrastructure — decision variables, affine matrix expressions, block
//!   LMIs, translation to clarabel's conic form, diagonal scaling, and an independent f64
//!   verification of every answer.
//! * [`lmis`]: the observer-design LMIs of the thesis ((3-15), (3-29), (3-42), (4-13)), their
//!   verification, and existence condition (iii).
//! * [`turbine_ts`]: the Takagi–Sugeno model of the benchmark wind turbine (thesis sections
//!   7.2–7.3), built from the turbine's parameters and aerodynamics into an
//!   [`estimation::Model`]: the input of the design, used by `fdid-turbine-model`.

pub mod lmis;
pub mod sdp;
pub mod turbine_ts;
