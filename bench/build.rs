//! Records the source revision the benchmarks are built from, so every
//! result names the code that produced it (not the checkout at run time).

fn main() {
    let revision = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map_or_else(|| "unknown".into(), |s| s.trim().to_string());
    println!("cargo:rustc-env=DVG_BENCH_REVISION={revision}");
    // Rebuild when HEAD moves or the index changes (a commit, a checkout;
    // `logs/HEAD` grows with every commit, HEAD itself names the branch).
    for path in ["../.git/HEAD", "../.git/index", "../.git/logs/HEAD"] {
        println!("cargo:rerun-if-changed={path}");
    }
}
