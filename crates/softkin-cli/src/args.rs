//! Command-line arguments.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::{Path, PathBuf};

/// softkin — kinematic models of soft pneumatic actuators: conventional and extended PCC and
/// the cubic Hermite spline, fitted to simulated or measured deformations.
#[derive(Debug, Parser)]
#[command(name = "softkin", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fit kinematic representations to every sample of a dataset and print the error table.
    ///
    /// Writes one softkin-fits JSON file per representation. A sample that cannot be used
    /// (malformed, fewer than 3 paths, a missing tip marker…) is listed on stderr with the reason
    /// and in the fits file's `rejected` list; the other samples are still fitted and written,
    /// and the exit status is then 2 (0 with --allow-rejected).
    Fit(FitArgs),
    /// Simulate an actuator design with the built-in Cosserat-rod solver: one load case, or a
    /// sweep of pressures (Latin hypercube with --cases/--seed, or a grid with --grid).
    ///
    /// Pressures accept unit suffixes in any case: 23000, 23000Pa, 23kPa, 230mbar, 0.23bar, 3.3psi (and 0.023MPa, as written). A case that does
    /// not converge is reported on stderr and recorded under `failed` in the dataset.
    Simulate(SimulateArgs),
    /// Real FEA: mesh the design with gmsh and solve load cases with CalculiX, in a resumable
    /// campaign folder (one subfolder per case); `softkin fea collect` merges it into a dataset.
    ///
    /// Needs `gmsh` and `ccx` (Debian: apt-get install -y gmsh calculix-ccx). Rerunning the
    /// same command resumes: finished cases are kept, an interrupted one (or one whose files
    /// are corrupt) is redone, failed ones with --retry-failed.
    ///
    /// Exit status: 0 when every case run ended done or at a limit point of the design, 3 when
    /// a case failed in this run (its reason is in its status.json and printed), 2 for bad input.
    Fea(FeaArgs),
    /// Learn the map from actuation (pressures, and gravity when it varies) to configuration
    /// parameters with a neural network; writes a model folder (safetensors + JSON metadata).
    Train(TrainArgs),
    /// Predict the configuration for given pressures with a trained model; prints it and
    /// writes the predicted backbone and tip frame as JSON.
    Predict(PredictArgs),
    /// Inverse kinematics: the chamber pressures that put a trained model's tip at a target
    /// position (optionally with a tip tangent), for one target or a trajectory (CSV).
    ///
    /// Pressures stay inside the model's training range (or a tighter box, --min-pressure /
    /// --max-pressure). A trajectory is solved in order, each target warm-started from the one
    /// before. JSON or CSV by the output's extension; JSON on stdout without --output.
    ///
    /// Exit status: 0 when every target is reached (error ≤ --tolerance), 3 when some are not
    /// (each still written with the closest reachable pose), 2 for bad input (a malformed row is
    /// reported by line; the other rows are still solved and written).
    Ik(IkArgs),
    /// Forward kinematics of a robot from its fits: every segment's curve and frames along it,
    /// and the end pose, in the robot's base frame (JSON, format softkin-fk; docs/robot.md).
    ///
    /// The chain is rebuilt from the fits file alone: segment 0 on its measured base, segment k
    /// on segment k − 1's fitted tip frame composed with the measured mounting (what a planner
    /// using the model sees), or each segment on its own measured base with --measured-bases.
    /// One fits file for all segments, or one per segment (segment k from the k-th) for a mix
    /// of representations. JSON on stdout without --output.
    Fk(FkArgs),
    /// Judge a trained model on a test dataset by the shape error of its predictions against
    /// the true backbones (mean deviation, tip position and angle errors).
    Evaluate(EvaluateArgs),
    /// Draw figures from softkin's files: a sample's shape with fitted models, error
    /// distributions, training curves. SVG or PNG by the output's extension.
    #[command(subcommand)]
    Plot(PlotCommand),
    /// Fit the built-in rod model's calibration terms (bending and axial stiffness factors, the
    /// chamber force and its growth with pressure) to an FEA dataset of the same design; writes
    /// the design with a [calibration] table and a per-sample report (JSON).
    ///
    /// The dataset must record the design's hash (`softkin fea collect` and `softkin simulate`
    /// do) and hold only finished solves. Solves listed in the dataset's `source.holdout` are
    /// left out of the fit and reported as held out.
    Calibrate(CalibrateArgs),
    /// Convert a dataset between its forms: JSON, NumPy (.npz) and the CSV pair, chosen by each
    /// path's extension (`.csv`, or an existing folder, for samples.csv + points.csv).
    ///
    /// Every sample is checked as by any command that reads a dataset; rejected samples are
    /// listed and left out, and the exit status is then 2 (nothing is written) unless
    /// --allow-rejected. Forms that cannot hold the dataset are refused, naming the sample
    /// (NPZ: samples of unequal shape; CSV: inputs or tip frames).
    Convert(ConvertArgs),
    /// The main job: simulate the paper's two load cases and a seeded sweep of the built-in
    /// actuator, fit the three representations, and print the paper-style comparison table.
    ///
    /// Then it trains a PCC and a Hermite network on the sweep (pressure → configuration),
    /// evaluates both on held-out cases by the shape error of their predictions, and draws the
    /// figures. It writes into --output: the datasets (paper-cases.json, sweep.json,
    /// held-out.json), their fits (fits-*.{pcc,epcc,hermite}.json), the models (model-pcc,
    /// model-hermite), and the figures (shape-paper-1.png, shape-paper-2.png, errors-sweep.png,
    /// training-*.png). Last, inverse kinematics on the Hermite model: a circle of targets
    /// (ik-circle-targets.csv), the pressures found and their re-simulated tips
    /// (ik-circle.json, ik-circle.png). Then the robot study, and view.html: the sweep in 3-D
    /// with every model and the IK circle (`softkin view`). About ten seconds on two cores
    /// (release build).
    Demo(DemoArgs),
    /// An interactive 3-D view of a dataset in one self-contained HTML page: every sample's
    /// backbone, surface paths, each model's curve in its colour and the tip frames (t, n, b)
    /// of the data and the models, with a slider over the samples (the arrow keys step it).
    ///
    /// The page embeds plotly.js and opens in any browser without network access. Robots are
    /// drawn segment by segment with their models chained; --fk adds a robot's forward
    /// kinematics, --ik an IK result's targets and tips. A dataset of many samples is shown by
    /// an evenly spaced subset (the page says which) so that the page stays under ~16 MB.
    View(ViewArgs),
}

#[derive(Debug, Args)]
pub struct ViewArgs {
    /// The dataset to show (JSON, .npz, or the CSV pair).
    #[arg(long)]
    pub dataset: PathBuf,
    /// softkin-fits files of the dataset (one per model), drawn in the shape figures' colours.
    #[arg(long, num_args = 1..)]
    pub fits: Vec<PathBuf>,
    /// A softkin-fk file (`softkin fk`) of the dataset's robots, or of a robot prediction
    /// (shown with every sample).
    #[arg(long)]
    pub fk: Option<PathBuf>,
    /// A softkin-ik JSON file (`softkin ik --output ….json`): its targets, the model's tips and
    /// (with `--verify`) the re-simulated tips.
    #[arg(long)]
    pub ik: Option<PathBuf>,
    /// The sample the page opens on (default: the dataset's first); always among those shown.
    #[arg(long)]
    pub sample: Option<String>,
    /// HTML file to write (.html).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// The representations `fit` and `train` can use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModelChoice {
    /// Conventional PCC: one arc (κ, φ, ℓ).
    Pcc,
    /// Extended PCC: straight base, arc, straight tip.
    Epcc,
    /// The cubic Hermite spline (paper eqs. 2–8).
    Hermite,
    /// All three.
    All,
}

#[derive(Debug, Args)]
pub struct FkArgs {
    /// Fits file(s) of a robot dataset (`softkin fit` on samples with `segments`): one, or one
    /// per segment in order, for a mix of representations.
    #[arg(long, num_args = 1.., required_unless_present = "prediction", conflicts_with = "prediction")]
    pub fits: Vec<PathBuf>,
    /// A robot prediction (`softkin predict` with a robot model): the chain of its predicted
    /// configurations, on the mountings the model measured in its training data (or the
    /// robot description's, with --robot).
    #[arg(long)]
    pub prediction: Option<PathBuf>,
    /// The robot description the prediction is of (robot.toml; `--robot` alone: the built-in
    /// arm): its segment and chamber counts are checked against the prediction, and the chain
    /// is built on its mountings.
    #[arg(long, requires = "prediction", num_args = 0..=1, default_missing_value = BUILT_IN_ROBOT)]
    pub robot: Option<PathBuf>,
    /// The sample to rebuild (default: every robot sample of the first fits file).
    #[arg(long)]
    pub sample: Option<String>,
    /// Points per segment, base to tip (at least 2).
    #[arg(long, default_value_t = 50)]
    pub points: usize,
    /// Where the points lie along each segment: `length` (equal fractions of its arc length)
    /// or `parameter` (equal steps of its curve parameter u; for a spline not equally spaced).
    #[arg(long, value_enum, default_value = "length")]
    pub at: StationChoice,
    /// Place every segment on its measured base frame instead of on the fitted tip of the
    /// segment before (each segment's own error only, no propagation).
    #[arg(long)]
    pub measured_bases: bool,
    /// JSON file to write (default: stdout).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum StationChoice {
    /// Equal fractions of each segment's arc length.
    Length,
    /// Equal steps of each segment's curve parameter.
    Parameter,
}

#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// The dataset to read (.json, .npz, .csv or a folder with samples.csv and points.csv).
    pub input: PathBuf,
    /// The dataset to write (.json, .npz, .csv or an existing folder).
    pub output: PathBuf,
    /// Write the usable samples even when some were rejected (exit status 0).
    #[arg(long)]
    pub allow_rejected: bool,
}

#[derive(Debug, Args)]
pub struct FitArgs {
    /// Representation to fit.
    #[arg(
        long = "representation",
        alias = "model",
        value_name = "REPRESENTATION",
        value_enum
    )]
    pub model: ModelChoice,
    /// Dataset: a softkin-dataset JSON file, a NumPy `.npz`, a samples.csv (with points.csv
    /// beside it), or a folder holding samples.csv and points.csv (`--input` is the older name).
    #[arg(
        long = "dataset",
        visible_alias = "input",
        value_name = "DATASET",
        required_unless_present = "dataset_arg",
        conflicts_with = "dataset_arg"
    )]
    pub input: Option<PathBuf>,
    /// The dataset, given without `--dataset` (`softkin fit --representation pcc d.json`).
    #[arg(value_name = "DATASET", id = "dataset_arg")]
    pub dataset_arg: Option<PathBuf>,
    /// Fits file to write. For a single representation, exactly this path; for
    /// `--representation all`, the representation's name goes before the extension (fits.json → fits.pcc.json, fits.epcc.json,
    /// fits.hermite.json). Default: `<input stem>.<representation>.fits.json` in the current folder.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Exit 0 even when some samples were rejected (they are still reported).
    #[arg(long)]
    pub allow_rejected: bool,
    /// What the Hermite fit minimises: the mean deviation (the paper's choice) or the sum of
    /// squared deviations (faster; what the paper's least-squares solver did).
    #[arg(long, value_enum, default_value_t = ObjectiveChoice::MeanDeviation)]
    pub objective: ObjectiveChoice,
    /// The robot the data were measured on (TOML; docs/robot.md; `--robot` alone: the built-in
    /// arm): its mountings stand in for the base frames of backbone-only segments (no paths,
    /// no `base_frame`), composed with the previous segment's tip frame (its `tip_frame`, else
    /// its backbone carried by double reflection: no twist assumed). A robot sample with
    /// another number of segments, or a one-actuator sample, is rejected.
    #[arg(long, num_args = 0..=1, default_missing_value = BUILT_IN_ROBOT)]
    pub robot: Option<PathBuf>,
}

impl FitArgs {
    /// The dataset, given as `--dataset` or positionally (clap requires one of the two).
    pub fn dataset(&self) -> &Path {
        self.input
            .as_deref()
            .or(self.dataset_arg.as_deref())
            .unwrap_or(Path::new(""))
    }
}

/// `--objective` values, spelled as `softkin::Objective` names them (and the Python package
/// takes them); the older spellings stay accepted, unlisted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ObjectiveChoice {
    /// Minimise the mean deviation.
    #[value(name = "mean_deviation", alias = "mean", alias = "mean-deviation")]
    MeanDeviation,
    /// Minimise the sum of squared deviations.
    #[value(name = "least_squares", alias = "least-squares")]
    LeastSquares,
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Actuator design (TOML) the dataset was made of. Default: the built-in design.
    #[arg(long)]
    pub design: Option<PathBuf>,
    /// The FEA dataset (softkin-dataset JSON, e.g. from `softkin fea collect`).
    #[arg(long)]
    pub fea: PathBuf,
    /// The calibrated design file to write (the design's text with its [calibration] table).
    #[arg(short, long)]
    pub output: PathBuf,
    /// The per-sample report to write. Default: the output's name with `.report.json`.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// RK4 steps along the rod in every solve.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// Levenberg–Marquardt iterations allowed for the fit.
    #[arg(long, default_value_t = 60)]
    pub max_iterations: usize,
    /// Calibrate on a campaign collected before it finished (`softkin fea collect --partial`):
    /// its failed and unfinished cases are left out (the converged load levels of a failed
    /// solve too), and held-out solves that have no sample yet are skipped; both are listed on
    /// stderr. Without it such a dataset is refused.
    #[arg(long)]
    pub partial: bool,
}

/// What `--robot` without a file stands for: the built-in arm.
pub const BUILT_IN_ROBOT: &str = "built-in";

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Solve pressures beyond the design's plausible bound (twice its recorded working range,
    /// or ten times the body's Young's modulus without one), and keep solutions whose fibres
    /// strain beyond the rod model's range of validity (-30 % to +50 %; such a case is listed
    /// as failed otherwise, with its strains); both refused by default.
    #[arg(long)]
    pub allow_beyond_range: bool,
    /// Actuator design (TOML). Default: the built-in design (designs/bending-actuator.toml).
    #[arg(long)]
    pub design: Option<PathBuf>,
    /// A robot (TOML: segments, base first, each a design and its mounting; docs/robot.md)
    /// instead of one actuator: the chain is solved as a whole and every sample lists its
    /// `segments`, in the robot's base frame. `--robot` without a file (or `--robot built-in`):
    /// the built-in arm (designs/robots/three-segment-arm.toml: the built-in actuator three
    /// times, 60° apart).
    #[arg(long, conflicts_with = "design", num_args = 0..=1, default_missing_value = BUILT_IN_ROBOT)]
    pub robot: Option<PathBuf>,
    /// Chamber pressures, one per chamber, comma-separated (e.g. 230mbar,0,0; for a robot every
    /// chamber of every segment, segment by segment). For a sweep: the upper end of each
    /// chamber's range (default: the design's working range, [range] max_pressure, or 250mbar).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub pressure: Option<Vec<String>>,
    /// Gravity in the base frame [m/s²], e.g. 0,-9.81,0. Default: none.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub gravity: Option<Vec<f64>>,
    /// Dead tip force in the base frame [N].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub tip_force: Option<Vec<f64>>,
    /// Dead tip moment in the base frame [N·m].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub tip_moment: Option<Vec<f64>>,
    /// Points per surface path (and backbone), base to tip.
    #[arg(long, default_value_t = 50)]
    pub points: usize,
    /// RK4 steps along the rod (the solver's resolution; error falls as steps⁻⁴).
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// Levenberg–Marquardt iterations allowed per shooting attempt before a case is failed.
    #[arg(long, default_value_t = 50)]
    pub max_iterations: usize,
    /// Sweep: this many load cases, Latin hypercube over [0, pressure] per chamber.
    #[arg(long, conflicts_with = "grid")]
    pub cases: Option<usize>,
    /// Seed of the Latin hypercube (same seed, same cases, identical file).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Sweep: a grid of this many pressures per chamber over [0, pressure].
    #[arg(long)]
    pub grid: Option<usize>,
    /// Sample ids are PREFIX-0001, PREFIX-0002, …: distinct prefixes keep the samples of
    /// distinct sweeps (training, held-out) apart.
    #[arg(long, default_value = "case")]
    pub id_prefix: String,
    /// Dataset file to write: softkin-dataset JSON, or the NumPy form for a `.npz` name.
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Folder the demo writes its files into (created if missing).
    #[arg(short, long, default_value = "softkin-demo")]
    pub output: PathBuf,
    /// Also solve the paper's two cases with CalculiX (needs gmsh and ccx; on the built-in
    /// design's own mesh about half an hour on two cores: the demo shows the committed FEA
    /// reference without it) and print the FEA comparison beside the built-in simulator's.
    #[arg(long)]
    pub fea: bool,
    /// Element size of the demo's FEA mesh [m; or with a unit: 0.8mm]. Default: the design's
    /// `[mesh] size` (an extruded mesh's layers scale with it).
    #[arg(long, value_parser = crate::simulate::parse_length)]
    pub fea_mesh_size: Option<f64>,
}

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct FeaArgs {
    #[command(subcommand)]
    pub command: Option<FeaCommand>,
    #[command(flatten)]
    pub run: FeaRunArgs,
}

#[derive(Debug, Subcommand)]
pub enum FeaCommand {
    /// Merge a campaign's finished cases (all shards) into a softkin-dataset; failed cases are
    /// listed under `failed` with their reason.
    ///
    /// Prints the cases by state (done, limit, failed, being solved, interrupted, pending,
    /// corrupt). Exit status 0 when every case is done or at its limit point (or with
    /// --partial), 3 otherwise (the dataset is written either way); a case whose files cannot
    /// be read is skipped and listed, never the reason the whole campaign fails.
    Collect(FeaCollectArgs),
    /// Take the solved cases of a dataset collected earlier from the same campaign (its folder
    /// lost, or a shard run on another machine) into a campaign folder, so that running the
    /// campaign does not solve them again and `collect` merges them with the cases solved here.
    ///
    /// The dataset must be FEA of the campaign's design on its mesh and load steps, its cases
    /// the campaign's; only its `done` cases are taken, a case the folder finished itself is
    /// kept. To create the folder and import in one go, run the campaign with --resume-from.
    Import(FeaImportArgs),
    /// Run the campaign on a Slurm cluster: write the campaign folder and a job array whose
    /// tasks are runners sharing it (each solves whole cases, taking those no other task holds,
    /// with --cpus-per-task threads for ccx), plus a collect job that merges the dataset once
    /// the array has ended (--dependency=afterany); print how to submit them, or submit them.
    ///
    /// Takes the campaign options of `softkin fea`. The folder must be on a file system every
    /// node sees at the same path (README, "Running on a cluster"). A task cancelled, requeued
    /// or killed loses only its case in flight: another task, or the next submission of the
    /// same command, redoes it.
    Slurm(Box<FeaSlurmArgs>),
}

#[derive(Debug, Args)]
pub struct FeaSlurmArgs {
    #[command(flatten)]
    pub run: FeaRunArgs,
    /// Array tasks: runners over the shared campaign folder (at most the number of cases).
    #[arg(long)]
    pub tasks: usize,
    /// CPUs of each task; each of its ccx runs gets cpus-per-task / --jobs threads.
    #[arg(long, default_value_t = 1)]
    pub cpus_per_task: usize,
    /// The partition to run in (default: the cluster's).
    #[arg(long)]
    pub partition: Option<String>,
    /// Time limit of each array task, as sbatch takes it: MINUTES, MINUTES:SECONDS,
    /// HOURS:MINUTES:SECONDS, DAYS-HOURS, DAYS-HOURS:MINUTES or DAYS-HOURS:MINUTES:SECONDS
    /// (default: the partition's). A task stopped at its limit loses its case in flight only.
    #[arg(long)]
    pub time: Option<String>,
    /// An extra #SBATCH option for both jobs, as sbatch takes it (--sbatch=--account=proj,
    /// --sbatch=--mem=4G, --sbatch=--requeue); may be given more than once.
    #[arg(long = "sbatch", value_name = "OPTION", allow_hyphen_values = true)]
    pub sbatch: Vec<String>,
    /// The softkin binary the jobs run, as the nodes see it (default: this one).
    #[arg(long)]
    pub softkin: Option<PathBuf>,
    /// The dataset the collect job writes (default: CAMPAIGN.json beside the folder).
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// Submit the jobs with sbatch and print their ids.
    #[arg(long)]
    pub submit: bool,
}

#[derive(Debug, Args)]
pub struct FeaImportArgs {
    /// The campaign folder (made by `softkin fea … --campaign DIR`).
    #[arg(long)]
    pub campaign: PathBuf,
    /// Datasets written by `softkin fea collect` of the same campaign.
    #[arg(required = true)]
    pub datasets: Vec<PathBuf>,
}

#[derive(Debug, Args)]
pub struct FeaCollectArgs {
    /// The campaign folder.
    #[arg(long)]
    pub campaign: PathBuf,
    /// Dataset file to write: softkin-dataset JSON, or the NumPy form for a `.npz` name.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Write the dataset even when cases are unfinished, failed or corrupt (exit status 0);
    /// without it such a campaign is still collected but the exit status is 3.
    #[arg(long)]
    pub partial: bool,
    /// Hold out every K-th solve (case-000K, case-00(2K), …) for checking a calibration:
    /// listed in the dataset's `source.holdout`, which `softkin calibrate` leaves out of its fit.
    #[arg(long)]
    pub holdout_every: Option<usize>,
}

#[derive(Debug, Args)]
pub struct FeaRunArgs {
    /// Solve pressures beyond the design's plausible bound (twice its recorded working range,
    /// or ten times the body's Young's modulus without one); refused by default.
    #[arg(long)]
    pub allow_beyond_range: bool,
    /// Actuator design (TOML). Default: the built-in design.
    #[arg(long)]
    pub design: Option<PathBuf>,
    /// One load case: chamber pressures (23000, 23kPa, 230mbar…). For --cases: the upper end
    /// of each chamber's range (default: the design's working range, [range] max_pressure, or
    /// 250mbar).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub pressure: Option<Vec<String>>,
    /// A seeded Latin hypercube of this many cases over [0, pressure] per chamber.
    #[arg(long, conflicts_with = "cases_file")]
    pub cases: Option<usize>,
    /// Seed of the Latin hypercube.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Cases from a CSV file (columns p0,p1,… in Pa and optionally gx,gy,gz).
    #[arg(long)]
    pub cases_file: Option<PathBuf>,
    /// Gravity in the base frame [m/s²] for every case (a CSV's own gravity columns win).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub gravity: Option<Vec<f64>>,
    /// Element size [m; or with a unit: 8mm, 0.8cm] (default: the design's [mesh] size).
    #[arg(long, value_parser = crate::simulate::parse_length)]
    pub mesh_size: Option<f64>,
    /// Points per output path [default: 50].
    #[arg(long)]
    pub points: Option<usize>,
    /// Cases solved at the same time; each ccx gets cores/jobs threads.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Threads of each ccx run (OMP_NUM_THREADS and CalculiX's CCX_NPROC_*), 1 to 1024
    /// (default: the machine's cores / --jobs).
    #[arg(long)]
    pub threads: Option<usize>,
    /// When the cases left are held by other runners sharing the folder (another process, or
    /// a cluster's node), wait for them instead of returning: each is finished by its holder,
    /// or taken over and solved once its lock goes stale (its runner killed: at once on this
    /// host, after 10 min without a heartbeat on another). What `fea slurm`'s tasks do.
    #[arg(long)]
    pub wait_locked: bool,
    /// Run only every N-th case, starting at i (`i/N`), for a cluster's job array.
    #[arg(long)]
    pub shard: Option<String>,
    /// Wall-clock limit of one ccx run [s] (default: none; a solve that keeps converging
    /// increments runs to its end, one that stops is ended by --stall-timeout).
    #[arg(long)]
    pub timeout: Option<f64>,
    /// A ccx run is stopped when no increment has converged for this long [s] (default: 30 min
    /// for a largest increment of 0.1 of the load, in proportion to it, at least 10 min, and
    /// never less than 10 × the run's slowest increment so far).
    #[arg(long)]
    pub stall_timeout: Option<f64>,
    /// Layer thickness of an extruded mesh along the axis [m; or with a unit: 8mm, 0.8cm]
    /// (default: the design's [mesh] axial_size, or 2 × the element size).
    #[arg(long, value_parser = crate::simulate::parse_length)]
    pub axial_size: Option<f64>,
    /// Find the limit point along the load direction of --pressure (with --gravity if given):
    /// ramp the load to --pressure with increments down to 1e-4 of it and report the
    /// bracket where equilibrium is lost (ballooning, snap-through), or that there is none up
    /// to --pressure. Such a case ends in the state `limit`, not `failed`.
    #[arg(long, conflicts_with_all = ["cases", "cases_file"])]
    pub find_limit: bool,
    /// Largest load increment of ccx's static steps, as a fraction of each step's load, in
    /// (0, 1]; it is also the first increment (default: the design's [mesh] max_increment, or
    /// 0.1; at most 0.05 with --find-limit). A smaller one takes more increments but lets
    /// Newton follow a strongly nonlinear path that a large first step overshoots: where a
    /// solve stops, rerun it smaller before taking the stop as the design's.
    #[arg(long)]
    pub max_increment: Option<f64>,
    /// Smallest load increment before ccx gives up, as a fraction of the step's load, in
    /// (0, --max-increment] (default: the design's [mesh] min_increment, or 1e-3; at most 1e-4
    /// with --find-limit).
    #[arg(long)]
    pub min_increment: Option<f64>,
    /// Redo the cases that failed in an earlier run (with this run's --timeout, --stall-timeout,
    /// --jobs: options that do not change the physics). Cases at a limit point are kept: that
    /// is the design.
    #[arg(long)]
    pub retry_failed: bool,
    /// The campaign folder (created, or resumed when it holds the same campaign). Given alone
    /// (no load, design or mesh options), an existing folder is resumed as it was created.
    #[arg(long)]
    pub campaign: Option<PathBuf>,
    /// Before running, take the solved cases of this dataset, collected earlier from the same
    /// campaign in another folder (lost, or on another machine), into the campaign folder:
    /// they are not solved again, and `softkin fea collect` merges them (see `softkin fea
    /// import`). May be given more than once.
    #[arg(long, value_name = "DATASET")]
    pub resume_from: Vec<PathBuf>,
}

#[derive(Debug, Subcommand)]
pub enum PlotCommand {
    /// One sample: backbone, surface paths and each fitted model in x–z, y–z, x–y and
    /// isometric views (equal scales, mm), with tip frames as t/n/b arrows, and each model's
    /// distance from the backbone along the body.
    Shape(PlotShapeArgs),
    /// Per model, box plots over the dataset of the mean deviation and tip angle errors.
    Errors(PlotErrorsArgs),
    /// Training and validation loss per epoch of a trained model.
    Training(PlotTrainingArgs),
    /// An inverse-kinematics result (`softkin ik` JSON): targets, the model's and the true tips
    /// seen along the base axis, and the pressures found along the path.
    Ik(PlotIkArgs),
}

#[derive(Debug, Args)]
pub struct PlotIkArgs {
    /// A softkin-ik JSON file (`softkin ik --output ….json`; `--verify` adds the true tips).
    #[arg(long)]
    pub results: PathBuf,
    /// Figure file, .svg or .png.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Size in pixels.
    #[arg(long, default_value = "1400x650", value_parser = parse_size)]
    pub size: (u32, u32),
}

/// Figure size in pixels, `WIDTHxHEIGHT`.
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once('x').ok_or_else(|| {
        format!("{s:?} is not a size; write WIDTHxHEIGHT in pixels, e.g. 1400x1100")
    })?;
    let px = |v: &str| match v.trim().parse::<u32>() {
        Ok(n) if (100..=10_000).contains(&n) => Ok(n),
        _ => Err(format!("{v:?} is not a pixel count between 100 and 10000")),
    };
    Ok((px(w)?, px(h)?))
}

#[derive(Debug, Args)]
pub struct PlotShapeArgs {
    /// The dataset the fits were made from.
    #[arg(long)]
    pub dataset: PathBuf,
    /// One or more softkin-fits files (one per model).
    #[arg(long, num_args = 1.., required = true)]
    pub fits: Vec<PathBuf>,
    /// The sample to draw (default: the first sample of the dataset).
    #[arg(long)]
    pub sample: Option<String>,
    /// Figure file, .svg or .png.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Size in pixels.
    #[arg(long, default_value = "1400x1100", value_parser = parse_size)]
    pub size: (u32, u32),
}

#[derive(Debug, Args)]
pub struct PlotErrorsArgs {
    /// One or more softkin-fits files (one per model).
    #[arg(long, num_args = 1.., required = true)]
    pub fits: Vec<PathBuf>,
    /// Figure file, .svg or .png.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Size in pixels.
    #[arg(long, default_value = "1200x900", value_parser = parse_size)]
    pub size: (u32, u32),
}

#[derive(Debug, Args)]
pub struct PlotTrainingArgs {
    /// A model folder written by `softkin train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Figure file, .svg or .png.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Size in pixels.
    #[arg(long, default_value = "1000x650", value_parser = parse_size)]
    pub size: (u32, u32),
}

/// A representation to learn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LearnModel {
    /// Conventional PCC (κ, φ, ℓ).
    Pcc,
    /// Extended PCC.
    Epcc,
    /// Cubic Hermite spline.
    Hermite,
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Training dataset (softkin-dataset JSON, NPZ or the CSV pair); its samples are fitted first.
    #[arg(long)]
    pub dataset: PathBuf,
    /// Representation whose parameters the network predicts; `all` trains one network per
    /// representation, into `<output>-pcc`, `<output>-epcc` and `<output>-hermite`.
    #[arg(
        long = "representation",
        alias = "model",
        value_name = "REPRESENTATION",
        value_enum
    )]
    pub model: ModelChoice,
    /// Hidden layer widths, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "64,64")]
    pub hidden: Vec<usize>,
    /// Activation: tanh, relu, gelu or silu.
    #[arg(long, default_value = "tanh")]
    pub activation: String,
    /// What training minimises. `shape` (the default): the predicted curve against the
    /// sample's fitted one, in metres — the mean squared distance of 16 points along it (at
    /// u = 1/16 … 1), plus the squared tip position error, plus the tip tangent error (rad)
    /// times a tenth of the curve's length, squared — in its Gauss–Newton form. `parameters`:
    /// the mean squared error of the standardised encoded parameters. Early stopping watches
    /// the same loss of the decoded predictions on the validation samples (for `shape`, the
    /// mean over samples of its root: a shape error in metres).
    #[arg(long, value_enum, default_value = "shape")]
    pub loss: LossChoice,
    /// The optimiser: full-batch L-BFGS (`lbfgs`, the default; an epoch is one iteration) or
    /// mini-batch Adam (`adam`, with --batch-size and --learning-rate).
    #[arg(long, value_enum, default_value = "lbfgs")]
    pub optimizer: OptimizerChoice,
    /// Train on samples whose fit did not converge too (a Hermite scale at its bound, …).
    /// Without it they are left out, counted on stderr and named in model.json
    /// (`training.unconverged_ids`).
    #[arg(long)]
    pub keep_unconverged: bool,
    /// The weight of the tip position in the shape loss, relative to the mean squared point
    /// error (1: the tip counts as much as the whole curve); higher trades shape for tip.
    #[arg(long, default_value_t = softkin_learn::shape_loss::DEFAULT_TIP_WEIGHT)]
    pub tip_weight: f64,
    /// Maximum epochs (early stopping on the validation loss usually ends sooner).
    #[arg(long, default_value_t = 2000)]
    pub epochs: usize,
    /// Mini-batch size (Adam).
    #[arg(long, default_value_t = 32)]
    pub batch_size: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 3e-3)]
    pub learning_rate: f64,
    /// Fraction of the samples held out for validation and early stopping.
    #[arg(long, default_value_t = 0.15)]
    pub validation_fraction: f64,
    /// Epochs without validation improvement before training stops.
    #[arg(long, default_value_t = 200)]
    pub patience: usize,
    /// Seed of the initial weights, the validation split and the batch order.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Model folder to write (created if missing).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Exit 0 even when some samples were rejected or left out of training (they are still
    /// reported); without it the exit status is then 2, as for `fit`.
    #[arg(long)]
    pub allow_rejected: bool,
    /// Train without the inputs that have the same value in every sample (a chamber never
    /// pressurised): the network ignores them and the model holds at that value only.
    /// Without it such a dataset is refused (exit status 2), naming the inputs.
    #[arg(long)]
    pub drop_constant_inputs: bool,
    /// For a robot dataset (samples with `segments`): learn every segment's configuration with
    /// `one` network for all of them (the default: it predicted the built-in arm's chain
    /// better, docs/robot.md) or one network per segment (`per-segment`, each from all the
    /// inputs). Ignored for one actuator.
    #[arg(long, value_enum, default_value = "one")]
    pub networks: NetworksChoice,
    /// For backbone-only robot data: the robot the data were measured on (TOML; `--robot`
    /// alone: the built-in arm), whose mountings stand in for the base frames the data cannot
    /// give, as for `fit --robot`.
    #[arg(long, num_args = 0..=1, default_missing_value = BUILT_IN_ROBOT)]
    pub robot: Option<PathBuf>,
}

/// What training minimises (`softkin_learn::Loss`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LossChoice {
    /// The shape error in metres.
    Shape,
    /// The standardised parameter error.
    Parameters,
}

/// The optimiser (`softkin_learn::Optimizer`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum OptimizerChoice {
    /// Full-batch L-BFGS.
    Lbfgs,
    /// Mini-batch Adam.
    Adam,
}

/// How a robot's segments are learned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum NetworksChoice {
    /// One network for every segment's outputs.
    One,
    /// One network per segment, each from all the inputs.
    PerSegment,
}

#[derive(Debug, Args)]
pub struct PredictArgs {
    /// Model folder written by `softkin train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Chamber pressures (units as for simulate: 23000, 23kPa, 230mbar).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "inputs"
    )]
    pub pressure: Option<Vec<String>>,
    /// Actuation inputs of a model trained on `inputs` instead of pressures.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub inputs: Option<Vec<f64>>,
    /// Gravity in the base frame [m/s²] (needed when the model takes gravity as an input).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub gravity: Option<Vec<f64>>,
    /// Refuse a model of another representation (a guard for scripts).
    #[arg(long, value_enum)]
    pub representation: Option<LearnModel>,
    /// Points of the predicted backbone, base to tip.
    #[arg(long, default_value_t = 50)]
    pub points: usize,
    /// JSON file for the predicted backbone and tip frame.
    #[arg(short, long, default_value = "prediction.json")]
    pub output: PathBuf,
}

#[derive(Debug, Args)]
pub struct IkArgs {
    /// Model folder written by `softkin train`: one actuator's, or a robot model (all
    /// chambers of all segments, the robot's end placed).
    #[arg(long)]
    pub model: PathBuf,
    /// One target tip position X,Y,Z in the base frame (metres, or with a unit: 2mm,0,95mm).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, value_parser = crate::simulate::parse_length, conflicts_with = "targets", required_unless_present = "targets")]
    pub target: Option<Vec<f64>>,
    /// Target tip tangent TX,TY,TZ for --target (any length; normalised).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub tangent: Option<Vec<f64>>,
    /// Target tip normal NX,NY,NZ for --target, with --tangent (the whole tip frame; made
    /// perpendicular to the tangent, within 1° of it).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        num_args = 1,
        requires = "tangent"
    )]
    pub normal: Option<Vec<f64>>,
    /// Weight of the normal error against the position error [m/rad], as --tangent-weight.
    #[arg(long, default_value_t = softkin_learn::DEFAULT_NORMAL_WEIGHT)]
    pub normal_weight: f64,
    /// The pressures a redundant solve stays closest to (one value for every chamber or one
    /// per chamber; units as for simulate). Default: the previous target's solution, zero for
    /// the first.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub rest: Option<Vec<String>>,
    /// For a robot model's --verify: the robot file to re-simulate (refused when it is not the
    /// robot the model was trained on). Default: the robot the model's training data record.
    #[arg(long, requires = "verify", conflicts_with = "design", num_args = 0..=1, default_missing_value = BUILT_IN_ROBOT)]
    pub robot: Option<PathBuf>,
    /// Weight of the tangent error against the position error [m/rad] (0.01: 1° counts as
    /// 0.17 mm).
    #[arg(long, default_value_t = softkin_learn::DEFAULT_TANGENT_WEIGHT)]
    pub tangent_weight: f64,
    /// A trajectory: CSV with a header row and columns x,y,z [m] and optionally tx,ty,tz (and
    /// an `id`); solved in order, warm-started.
    #[arg(long)]
    pub targets: Option<PathBuf>,
    /// A target is reached when its error is at most this (metres or with a unit).
    #[arg(long, default_value = "1e-6", value_parser = crate::simulate::parse_length)]
    pub tolerance: f64,
    /// Starting points of a cold solve (the first target, or one a warm start does not reach).
    #[arg(long, default_value_t = 8)]
    pub starts: usize,
    /// Levenberg–Marquardt iterations per start.
    #[arg(long, default_value_t = 100)]
    pub max_iterations: usize,
    /// Lower pressure bound, one value for every chamber or one per chamber (units as for
    /// simulate). Default: the model's training range.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub min_pressure: Option<Vec<String>>,
    /// Upper pressure bound (as --min-pressure).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub max_pressure: Option<Vec<String>>,
    /// Gravity in the base frame [m/s²]: needed for a model that takes gravity as an input;
    /// for --verify the gravity of the re-simulation (default: the model's training gravity).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub gravity: Option<Vec<f64>>,
    /// Re-simulate the pressures found with the rod model and report the true tip error next
    /// to the model's.
    #[arg(long)]
    pub verify: bool,
    /// Actuator design of the re-simulation (TOML). Default: the built-in design.
    #[arg(long, requires = "verify")]
    pub design: Option<PathBuf>,
    /// Refuse a model of another representation (a guard for scripts).
    #[arg(long, value_enum)]
    pub representation: Option<LearnModel>,
    /// File for the results: `.csv` for CSV, else JSON. Without it, JSON on stdout.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Model folder written by `softkin train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Test dataset (not used in training).
    #[arg(long)]
    pub dataset: PathBuf,
    /// Refuse a model of another representation (a guard for scripts).
    #[arg(long, value_enum)]
    pub representation: Option<LearnModel>,
    /// Another model folder (the learned PCC beside a learned spline, say), evaluated on the
    /// same samples: its mean deviation and tip position error are printed beside this one's.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// JSON file for the per-sample results and the summary.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Exit 0 even when some samples were rejected or could not be evaluated (they are still
    /// reported); without it the exit status is then 2, as for `fit`.
    #[arg(long)]
    pub allow_rejected: bool,
    /// For a robot model on backbone-only robot data: the robot the data were measured on
    /// (TOML; `--robot` alone: the built-in arm), whose mountings stand in for the base frames
    /// the data cannot give, as for `fit --robot`.
    #[arg(long, num_args = 0..=1, default_missing_value = BUILT_IN_ROBOT)]
    pub robot: Option<PathBuf>,
}
