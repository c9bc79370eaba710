//! Compiles the C shim of the variadic FMI 2.0 logger callback
//! (`src/cosim/fmi/logger_shim.c`; docs/cosim.md says why it is C), and tells
//! the code whether this compiler accepts AVX-512 target features (stable from
//! Rust 1.89; the project builds from 1.85): the hexahedron's batch kernel then
//! has an AVX-512VL copy (`src/fe/elements/hex8/batch.rs`).

use std::process::Command;

fn main() {
    println!("cargo:rerun-if-changed=src/cosim/fmi/logger_shim.c");
    cc::Build::new()
        .file("src/cosim/fmi/logger_shim.c")
        .warnings(true)
        .extra_warnings(true)
        .compile("armsim_fmi2_logger_shim");

    println!("cargo::rustc-check-cfg=cfg(avx512_kernels)");
    if rustc_minor().is_some_and(|minor| minor >= 89) {
        println!("cargo::rustc-cfg=avx512_kernels");
    }
}

/// The minor version of the compiler Cargo builds with (`rustc 1.95.0 (…)`), or
/// None if it cannot be told (then the AVX-512 copy is left out, which changes
/// no result).
fn rustc_minor() -> Option<u32> {
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let out = Command::new(rustc).arg("--version").output().ok()?;
    let text = String::from_utf8(out.stdout).ok()?;
    let version = text.split_whitespace().nth(1)?;
    let mut parts = version.split('.');
    (parts.next()? == "1").then_some(())?;
    parts.next()?.parse().ok()
}
