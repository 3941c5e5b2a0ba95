//! softkin's high-fidelity engine: the actuator design meshed by **gmsh** and solved by
//! **CalculiX** (`ccx`) with hyperelastic materials, NLGEOM, follower pressure in the chambers
//! and gravity; results read back as `softkin` samples.
//!
//! Both tools come from Debian's packages: `apt-get install -y gmsh calculix-ccx` (checked with
//! gmsh 4.8.4 and CalculiX 2.20). A missing tool is [`FeaError::ToolMissing`], whose message says
//! so.
//!
//! The pipeline, one module per stage:
//!
//! 1. [`geometry_script`]: design → gmsh `.geo`. Tetrahedra (`mesh.kind = "tetrahedra"`, the
//!    default): OpenCASCADE, cylinder or cone minus the annular-sector chambers, plus the cap,
//!    the surface-path lines fragmented in so that nodes lie on them, C3D10. Extruded
//!    (`"extruded"`): the cross-section as a polar grid of structured quadrilateral patches
//!    around a free core disc (grid lines at the chambers' radii and edges, the skin of a
//!    `[reinforcement]`, and the surface paths), extruded in layers through the base, the
//!    chambered part and the cap into C3D20R. [`mesh_design`] runs gmsh and reads the mesh
//!    ([`FeMesh`]) and its sets ([`ModelSets`]: clamped base, chamber-wall faces, path nodes
//!    base → tip).
//! 2. [`write_deck`]: mesh + [`LoadCase`] → CalculiX deck (the skin orthotropic in a
//!    cylindrical orientation; Yeoh / neo-Hookean with a finite D1
//!    from the Poisson ratio, density, clamped base, `*DLOAD` follower pressure and `GRAV`,
//!    `*STATIC` NLGEOM with the increment capped, relaxed `*CONTROLS`, results at several load
//!    fractions via `*TIME POINTS`).
//! 3. [`solve_case`]: run ccx with a wall-clock limit, read the `.dat` tables ([`parse_dat`]) and
//!    the `.sta` summary ([`parse_sta`]; an `.frd` reader is [`parse_frd`]), detect a ramp that
//!    stops short at a limit point of the design ("limit point near p = …", a [`LimitPoint`]) or
//!    fails otherwise, and return the deformed paths, resampled,
//!    as [`softkin::Sample`]s with [`Provenance`].
//! 4. [`Campaign`], [`run_campaign`], [`collect`]: many cases, each in its own folder, in
//!    parallel, resumable, shardable ([`Shard`]), merged into a [`softkin::Dataset`]. The solver
//!    is a [`CaseRunner`] ([`CalculixRunner`] for real), so tests can inject a fake.
//! 5. [`SlurmJob`]: a campaign on a Slurm cluster, as a job array of runners sharing the
//!    campaign folder by its case locks, and a collect job after it.
//!
//! Conventions (`docs/architecture.md`): SI units in every file and API (the mesh is written in m);
//! the actuator is clamped at z = 0 with its axis along +z; chamber 0 on +x; surface path 0 on −x,
//! paths counter-clockwise (180°, 300°, 60° for three). The library prints nothing; progress comes
//! through a callback ([`Progress`]).

#![warn(missing_docs)]

mod campaign;
mod cases;
mod deck;
mod error;
mod geometry;
mod mesh;
mod results;
mod slurm;
mod solve;
mod tools;

pub use softkin;
pub use softkin_sim;

pub use campaign::{
    case_id, collect, remove_stale_mesh_folders, run_campaign, threads_per_job, CalculixRunner,
    Campaign, CaseLock, CaseRunner, CaseSpec, CaseState, CaseStatus, ImportSummary, Progress,
    RunOptions, RunSummary, Shard, CAMPAIGN_FORMAT, LOCK_HEARTBEAT_S, LOCK_POLL_S, LOCK_STALE_S,
};
pub use cases::{cases_from_csv, latin_hypercube_cases};
pub use deck::{
    compressibility_d1, path_set_name, write_deck, FeaLoad, LoadCase, Ramp, StepOptions,
};
pub use error::{exit_text, FeaError, INSTALL_HINT};
pub use geometry::{check_design, geometry_script, MeshSettings, BODY_SET, CAP_SET, SKIN_SET};
pub use mesh::{ElementType, FeMesh, ModelSets, Part};
pub use results::{
    converged_displacement_increments, parse_dat, parse_frd, parse_sta, DatTable, Frd, FrdBlock,
    SolveProgress, StaRow,
};
pub use slurm::{parse_sbatch_job_id, SlurmJob, SlurmScripts, SlurmTime, MAX_SLURM_TASKS};
pub use solve::{
    check_timeout, load_mesh, mesh_design, resample_path, sample_id, solve_case, CaseOutcome,
    FeaOptions, LimitPoint, LoadPoint, MeshedModel, Provenance, Resample, GEO_FILE, JOB,
    LIMIT_POINT_COMPLIANCE_GROWTH, MAX_TIMEOUT_S, MESH_FILE, STALL_GROWTH,
};
pub use tools::{find_tool, interrupted, stop_on_signals, Tools};
