//! Links the system LAPACK and BLAS that clarabel's SDP code calls.
//!
//! clarabel's `sdp` feature calls LAPACK/BLAS through the `lapack`/`blas` FFI crates, which
//! only declare the symbols. On Debian the libraries come from the packages `liblapack-dev`
//! and `libblas-dev` (reference implementations; `libopenblas-dev` provides the same
//! `liblapack.so`/`libblas.so` names through update-alternatives and also works).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rustc-link-lib=dylib=lapack");
    println!("cargo:rustc-link-lib=dylib=blas");
}
