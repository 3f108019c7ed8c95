//! Records the git revision the launcher was built from (`git describe --always`), for the manifest every
//! run writes; "unknown" outside a git checkout.

fn main() {
    let describe = std::process::Command::new("git")
        .args(["describe", "--always"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty());
    if let Some(d) = describe {
        println!("cargo:rustc-env=AUVTB_GIT_DESCRIBE={d}");
    }
    // Re-run when a commit or checkout moves HEAD; never on every build (a missing path would mean that).
    println!("cargo:rerun-if-changed=build.rs");
    for p in [".git/HEAD", ".git/refs/heads", ".git/packed-refs"] {
        if std::path::Path::new(p).exists() {
            println!("cargo:rerun-if-changed={p}");
        }
    }
}
