//! Build script of the crates whose tests run gmsh and CalculiX (softkin-fea, softkin-cli).
//!
//! Stock libtest has no run-time skip: a test that finds no tools and returns would report `ok`
//! while checking nothing. So when gmsh or ccx is not on `PATH` at build time, this sets
//! `cfg(fea_tools_missing)` and those tests are marked ignored with the reason (`cargo test`
//! lists them as `ignored, gmsh/ccx not on PATH …`). With `SOFTKIN_FEA_TESTS=1` (CI) they are
//! never ignored, and a missing tool fails them. Installing a tool into a `PATH` folder rebuilds
//! (the folders are watched while a tool is missing). Likewise `cfg(slurm_missing)` for the
//! tests that start a Slurm cluster (munged, slurmctld, slurmd and Slurm's commands).

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(fea_tools_missing)");
    println!("cargo::rerun-if-env-changed=PATH");
    println!("cargo::rerun-if-env-changed=SOFTKIN_FEA_TESTS");
    let path = env::var_os("PATH").unwrap_or_default();
    let dirs: Vec<PathBuf> = env::split_paths(&path)
        .filter(|d| d.is_absolute() && d.is_dir())
        .collect();
    let have = ["gmsh", "ccx"]
        .iter()
        .all(|tool| dirs.iter().any(|d| d.join(tool).is_file()));
    let required = env::var("SOFTKIN_FEA_TESTS").as_deref() == Ok("1");
    if !have && !required {
        println!("cargo::rustc-cfg=fea_tools_missing");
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
    let have_slurm = slurm
        .iter()
        .all(|tool| dirs.iter().any(|d| d.join(tool).is_file()));
    if !have_slurm && !required {
        println!("cargo::rustc-cfg=slurm_missing");
    }
    if (!have || !have_slurm) && !required {
        for d in &dirs {
            println!("cargo::rerun-if-changed={}", d.display());
        }
    }
}
