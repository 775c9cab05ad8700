//! Gives every binary and test of this crate an rpath to the libtorch that torch-sys
//! linked against, so a learner started by hand finds its shared libraries without
//! LD_LIBRARY_PATH.
//!
//! When that libtorch carries its CUDA library (setup with DEADEND_CUDA=1), the linker
//! would drop `libtorch_cuda.so` as unused (nothing in Rust names its symbols) and the
//! learner would silently train on the CPU; `--no-as-needed` keeps it.
fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
        let cuda = std::path::Path::new(&lib).join("libtorch_cuda.so");
        println!("cargo:rerun-if-changed={}", cuda.display());
        if cuda.exists() {
            println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
            println!("cargo:rustc-link-arg=-ltorch_cuda");
            println!("cargo:rustc-link-arg=-Wl,--as-needed");
        }
    }
}
