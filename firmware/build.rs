//! Puts `memory.x` where cortex-m-rt's `link.x` finds it, and rebuilds when the test
//! vector changes.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    fs::copy("memory.x", out.join("memory.x")).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=SELFSENSE_MCU_VECTOR");
    println!("cargo:rerun-if-env-changed=SELFSENSE_MCU_BLOCK");
    if let Some(v) = env::var_os("SELFSENSE_MCU_VECTOR") {
        println!("cargo:rerun-if-changed={}", PathBuf::from(v).display());
    }
}
