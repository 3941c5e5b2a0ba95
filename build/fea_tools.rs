//! Build script of the crates whose tests run outside tools: gmsh and CalculiX (softkin-fea,
//! softkin-cli) and Chromium (softkin-cli's browser test of `softkin view`).
//!
//! Stock libtest has no run-time skip: a test that finds no tools and returns would report `ok`
//! while checking nothing. So when gmsh or ccx is not on `PATH` at build time, this sets
//! `cfg(fea_tools_missing)` and those tests are marked ignored with the reason (`cargo test`
//! lists them as `ignored, gmsh/ccx not on PATH …`); likewise `cfg(slurm_missing)` for the
//! tests that start a Slurm cluster (munged, slurmctld, slurmd and Slurm's commands), and
//! `cfg(browser_missing)` when `chromium` is not. With `SOFTKIN_FEA_TESTS=1` (CI; it covers
//! Slurm's too), resp. `SOFTKIN_BROWSER_TESTS=1`, they are never ignored, and a missing tool
//! fails them. Installing a tool into a `PATH` folder rebuilds (the folders are watched while a
//! tool is missing).

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(fea_tools_missing)");
    println!("cargo::rustc-check-cfg=cfg(browser_missing)");
    println!("cargo::rerun-if-env-changed=PATH");
    println!("cargo::rerun-if-env-changed=SOFTKIN_FEA_TESTS");
    println!("cargo::rerun-if-env-changed=SOFTKIN_BROWSER_TESTS");
    let path = env::var_os("PATH").unwrap_or_default();
    let dirs: Vec<PathBuf> = env::split_paths(&path)
        .filter(|d| d.is_absolute() && d.is_dir())
        .collect();
    let have = |tools: &[&str]| {
        tools
            .iter()
            .all(|tool| dirs.iter().any(|d| d.join(tool).is_file()))
    };
    let required = |switch: &str| env::var(switch).as_deref() == Ok("1");
    let mut watch = false;
    if !have(&["gmsh", "ccx"]) && !required("SOFTKIN_FEA_TESTS") {
        println!("cargo::rustc-cfg=fea_tools_missing");
        watch = true;
    }
    // The tests against a real Slurm (softkin-cli's `tests/slurm.rs`) start their own
    // single-node cluster: they need its daemons and commands (Debian: slurm-wlm, munge).
    println!("cargo::rustc-check-cfg=cfg(slurm_missing)");
    let slurm = [
        "munged",
        "slurmctld",
        "slurmd",
        "sbatch",
        "squeue",
        "scancel",
        "scontrol",
        "sinfo",
    ];
    if !have(&slurm) && !required("SOFTKIN_FEA_TESTS") {
        println!("cargo::rustc-cfg=slurm_missing");
        watch = true;
    }
    if !have(&["chromium"]) && !required("SOFTKIN_BROWSER_TESTS") {
        println!("cargo::rustc-cfg=browser_missing");
        watch = true;
    }
    if watch {
        for d in &dirs {
            println!("cargo::rerun-if-changed={}", d.display());
        }
    }
}
