//! Build script: with the `learn` feature, give the `hal` binaries, tests and
//! examples an rpath to libtorch's `lib/` directory, so they run without
//! `LD_LIBRARY_PATH`. torch-sys reports that directory to crates that depend
//! on it directly as `DEP_TCH_LIBTORCH_LIB` (its `links = "tch"` key).
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if std::env::var_os("CARGO_FEATURE_LEARN").is_none() {
        return;
    }
    if let Some(lib) = std::env::var_os("DEP_TCH_LIBTORCH_LIB") {
        let lib = lib.to_string_lossy();
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    }
}
