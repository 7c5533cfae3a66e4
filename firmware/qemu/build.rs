//! Puts memory.x on the linker path and embeds the blob named by
//! `DVG_BLOB` (default: blobs/two_goals.dvgb).
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
    let blob = env::var("DVG_BLOB").unwrap_or_else(|_| "blobs/two_goals.dvgb".into());
    fs::copy(&blob, out.join("policy.dvgb"))
        .unwrap_or_else(|e| panic!("cannot read DVG_BLOB `{blob}`: {e}"));
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=DVG_BLOB");
    println!("cargo:rerun-if-changed={blob}");
}
