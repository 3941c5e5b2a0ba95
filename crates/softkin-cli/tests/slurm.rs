//! `softkin fea slurm` against a real Slurm: each test starts a single-node cluster on
//! localhost (munged, slurmctld and slurmd, with a minimal slurm.conf of its own, in a
//! temporary folder, on ports of its own), runs a campaign's job array with real gmsh and ccx
//! over a small design, and stops the daemons when it ends, passed or failed.
//!
//! The slow tier (`cargo test -- --ignored`; `.ci/run` installs Debian's `slurm-wlm` and
//! `munge`). Without the Slurm daemons and commands on `PATH` at build time the tests are
//! listed as ignored with the reason; when the cluster cannot start (no daemons, a machine that
//! refuses them) a test prints why and returns, and with `SOFTKIN_FEA_TESTS=1` fails.
//! The tests are serialised: one cluster at a time.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

mod common;
use common::text;

/// The thick-walled actuator on 10 mm tetrahedra: a case solves in seconds.
const THICK_WALLS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../designs/thick-walls.toml"
);

/// The campaign options both tests use beside their cases: the small design, coarse.
const DESIGN_OPTIONS: &[&str] = &[
    "--design",
    THICK_WALLS,
    "--mesh-size",
    "0.010",
    "--points",
    "12",
    "--max-increment",
    "0.2",
    "--gravity",
    "0,-9.81,0",
    "--pressure",
    "100mbar,100mbar,100mbar",
];

/// Every daemon and wait is bounded: a test that hangs is killed with its cluster.
const CLUSTER_LIFETIME_S: u64 = 900;

static ONE_CLUSTER: Mutex<()> = Mutex::new(());

/// A single-node Slurm cluster of this test; its daemons are stopped when it is dropped.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
}

impl Cluster {
    /// Start munged, slurmctld and slurmd and wait for the node to be idle; `Err` says why
    /// the cluster could not start.
    fn start() -> Result<Cluster, String> {
        let dir = tempfile::Builder::new()
            .prefix("skslurm")
            .tempdir_in("/tmp")
            .map_err(|e| format!("no temporary folder: {e}"))?;
        let d = dir.path().to_path_buf();
        for sub in ["munge", "state", "spool", "log"] {
            std::fs::create_dir_all(d.join(sub)).map_err(|e| e.to_string())?;
        }
        // A fresh random key: whoever holds it can run jobs as root on this cluster.
        let mut key = vec![0u8; 1024];
        std::io::Read::read_exact(
            &mut std::fs::File::open("/dev/urandom").map_err(|e| e.to_string())?,
            &mut key,
        )
        .map_err(|e| format!("no random key: {e}"))?;
        write_private(&d.join("munge/munge.key"), &key)?;
        let conf = d.join("slurm.conf");
        std::fs::write(&conf, slurm_conf(&d)).map_err(|e| e.to_string())?;
        let mut cluster = Cluster {
            dir,
            conf,
            daemons: Vec::new(),
        };
        let socket = d.join("munge/socket");
        cluster.spawn(
            "munged",
            &[
                "--foreground",
                "--force",
                &format!("--socket={}", socket.display()),
                &format!("--key-file={}", d.join("munge/munge.key").display()),
                &format!("--pid-file={}", d.join("munge/pid").display()),
                &format!("--seed-file={}", d.join("munge/seed").display()),
            ],
        )?;
        wait_for(Duration::from_secs(10), || socket.exists())
            .map_err(|_| format!("munged did not start: {}", cluster.log("munged")))?;
        let conf_arg = cluster.conf.display().to_string();
        cluster.spawn("slurmctld", &["-D", "-f", &conf_arg])?;
        cluster.spawn("slurmd", &["-D", "-N", "localhost", "-f", &conf_arg])?;
        let idle = wait_for(Duration::from_secs(60), || {
            cluster
                .run("sinfo", &["-h", "-o", "%t"])
                .is_ok_and(|o| text(&o).0.trim() == "idle")
        });
        if idle.is_err() {
            let sinfo = cluster
                .run("sinfo", &["-h", "-o", "%t %E"])
                .map(|o| format!("{:?}", text(&o)))
                .unwrap_or_else(|e| e);
            return Err(format!(
                "the node did not become idle within 60 s (sinfo: {sinfo}); slurmctld: {}; \
                 slurmd: {}",
                cluster.log("slurmctld"),
                cluster.log("slurmd")
            ));
        }
        Ok(cluster)
    }

    /// Start a daemon (in the foreground, bounded by `timeout -s KILL`), its output logged.
    fn spawn(&mut self, name: &'static str, args: &[&str]) -> Result<(), String> {
        let log = std::fs::File::create(self.dir.path().join(format!("log/{name}.out")))
            .map_err(|e| e.to_string())?;
        let child = Command::new("timeout")
            .args(["-s", "KILL", &CLUSTER_LIFETIME_S.to_string(), name])
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .stdin(Stdio::null())
            .stdout(log.try_clone().map_err(|e| e.to_string())?)
            .stderr(log)
            .spawn()
            .map_err(|e| format!("cannot start {name}: {e}"))?;
        self.daemons.push((name, child));
        Ok(())
    }

    /// The last lines of a daemon's output.
    fn log(&self, name: &str) -> String {
        let text = std::fs::read_to_string(self.dir.path().join(format!("log/{name}.out")))
            .unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(8)..].join(" | ")
    }

    /// A Slurm command of this cluster.
    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn run(&self, program: &str, args: &[&str]) -> Result<Output, String> {
        self.command(program)
            .args(args)
            .output()
            .map_err(|e| format!("{program}: {e}"))
    }

    /// `softkin ARGS` in `dir`, talking to this cluster.
    fn softkin(&self, args: &[&str], dir: &Path) -> Output {
        self.command(env!("CARGO_BIN_EXE_softkin"))
            .args(args)
            .current_dir(dir)
            .env("RUST_BACKTRACE", "0")
            .output()
            .expect("run softkin")
    }

    /// Wait until none of the jobs `ids` is queued or running.
    fn wait_ended(&self, ids: &[&str], limit: Duration) {
        let list = ids.join(",");
        let ended = wait_for(limit, || {
            self.run("squeue", &["-h", "-j", &list, "-o", "%i"])
                .is_ok_and(|o| o.status.success() && text(&o).0.trim().is_empty())
        });
        assert!(
            ended.is_ok(),
            "jobs {list} still queued or running after {limit:?}: {:?}",
            self.run("squeue", &[]).map(|o| text(&o))
        );
    }

    /// `(JobState, ExitCode)` of each task of job `id` (one for a plain job).
    fn job_states(&self, id: &str) -> Vec<(String, String)> {
        let o = self.run("scontrol", &["-o", "show", "job", id]).unwrap();
        text(&o)
            .0
            .lines()
            .map(|l| (field(l, "JobState"), field(l, "ExitCode")))
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Jobs first (a failed test may leave some), then the daemons, controller last.
        let _ = self.run("scancel", &["--user=root", "--full"]);
        for (_, child) in self.daemons.iter_mut().rev() {
            // `timeout` passes SIGTERM on to its daemon.
            let _ = Command::new("kill")
                .args(["-TERM", &child.id().to_string()])
                .status();
            let until = Instant::now() + Duration::from_secs(10);
            while Instant::now() < until && matches!(child.try_wait(), Ok(None)) {
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn field(line: &str, key: &str) -> String {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix(&format!("{key}=")))
        .unwrap_or("?")
        .to_owned()
}

fn write_private(path: &Path, bytes: &[u8]) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::write(path, bytes).map_err(|e| e.to_string())?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
        .map_err(|e| e.to_string())
}

/// A minimal slurm.conf for one node on localhost with two CPUs: no cgroups (a VM or container
/// may not delegate them), no accounting database, root as the Slurm user.
fn slurm_conf(d: &Path) -> String {
    let port = 20_000 + (std::process::id() % 10_000) * 2;
    let p = |s: &str| d.join(s).display().to_string();
    format!(
        "ClusterName=softkintest\n\
         SlurmctldHost=localhost(127.0.0.1)\n\
         SlurmctldPort={port}\n\
         SlurmdPort={}\n\
         SlurmUser=root\n\
         SlurmdUser=root\n\
         AuthType=auth/munge\n\
         CredType=cred/munge\n\
         AuthInfo=socket={}\n\
         StateSaveLocation={}\n\
         SlurmdSpoolDir={}\n\
         SlurmctldPidFile={}\n\
         SlurmdPidFile={}\n\
         SlurmctldLogFile={}\n\
         SlurmdLogFile={}\n\
         ProctrackType=proctrack/linuxproc\n\
         TaskPlugin=task/none\n\
         SelectType=select/cons_tres\n\
         SelectTypeParameters=CR_CPU\n\
         SchedulerType=sched/builtin\n\
         AccountingStorageType=accounting_storage/none\n\
         JobCompType=jobcomp/none\n\
         JobAcctGatherType=jobacct_gather/none\n\
         MpiDefault=none\n\
         ReturnToService=2\n\
         SlurmdParameters=config_overrides\n\
         MinJobAge=3600\n\
         KillWait=10\n\
         NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 RealMemory=1000 State=UNKNOWN\n\
         PartitionName=test Nodes=localhost Default=YES MaxTime=INFINITE State=UP\n",
        port + 1,
        p("munge/socket"),
        p("state"),
        p("spool"),
        p("slurmctld.pid"),
        p("slurmd.pid"),
        p("log/slurmctld.log"),
        p("log/slurmd.log"),
    )
}

fn wait_for(limit: Duration, mut ready: impl FnMut() -> bool) -> Result<(), ()> {
    let until = Instant::now() + limit;
    while Instant::now() < until {
        if ready() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    if ready() {
        Ok(())
    } else {
        Err(())
    }
}

/// The test's cluster, or `None` (with a printed note) when it cannot start and that is
/// allowed; with `SOFTKIN_FEA_TESTS=1` it must start.
fn cluster() -> Option<Cluster> {
    match Cluster::start() {
        Ok(c) => Some(c),
        Err(why) => {
            assert!(
                std::env::var("SOFTKIN_FEA_TESTS").as_deref() != Ok("1"),
                "SOFTKIN_FEA_TESTS=1 but the test's Slurm cluster cannot start: {why}"
            );
            eprintln!(
                "note: skipping this Slurm test: its cluster cannot start: {why} \
                 (SOFTKIN_FEA_TESTS=1 makes it a failure; apt-get install -y slurm-wlm munge)"
            );
            None
        }
    }
}

/// The array and collect job ids `fea slurm --submit` printed.
fn submitted(o: &Output) -> (String, String) {
    let (out, err) = text(o);
    assert!(o.status.success(), "fea slurm --submit: {out} {err}");
    let after = |key: &str| {
        out.split(key)
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .unwrap_or_else(|| panic!("no `{key}` in {out}"))
            .to_owned()
    };
    (after("array job "), after("collect job "))
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// The samples of a dataset file by id.
fn samples(path: &Path) -> Vec<(String, Value)> {
    let mut v: Vec<(String, Value)> = read_json(path)["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| (s["id"].as_str().unwrap().to_owned(), s.clone()))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// The largest difference between the numbers of two JSON values of the same shape.
fn max_difference(a: &Value, b: &Value, at: &str) -> f64 {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => (x.as_f64().unwrap() - y.as_f64().unwrap()).abs(),
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}: lengths differ");
            x.iter()
                .zip(y)
                .enumerate()
                .map(|(i, (x, y))| max_difference(x, y, &format!("{at}[{i}]")))
                .fold(0.0, f64::max)
        }
        (Value::Object(x), Value::Object(y)) => {
            let keys: Vec<_> = x.keys().collect();
            assert_eq!(keys, y.keys().collect::<Vec<_>>(), "{at}: keys differ");
            x.iter()
                .map(|(k, v)| max_difference(v, &y[k], &format!("{at}.{k}")))
                .fold(0.0, f64::max)
        }
        _ => {
            assert_eq!(a, b, "{at}");
            0.0
        }
    }
}

fn copy_folder(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap().flatten() {
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

fn spawn_softkin(args: &[&str], dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_softkin"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run softkin")
}

fn with(options: &[&'static str], extra: &[&'static str]) -> Vec<&'static str> {
    let mut v = options.to_vec();
    v.extend_from_slice(extra);
    v
}

#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    all(not(fea_tools_missing), slurm_missing),
    ignore = "Slurm and munge were not on PATH when this test was built (apt-get install -y slurm-wlm munge)"
)]
#[cfg_attr(
    all(not(fea_tools_missing), not(slurm_missing)),
    ignore = "slow tier: starts a Slurm cluster and runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn a_job_array_gives_the_dataset_of_two_local_runners() {
    let _one = ONE_CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    let Some(cluster) = cluster() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let options = with(DESIGN_OPTIONS, &["--cases", "4", "--seed", "3"]);
    let write = |campaign: &'static str| {
        let args = with(
            &["fea", "slurm"],
            &with(
                &options,
                &[
                    "--tasks",
                    "2",
                    "--cpus-per-task",
                    "1",
                    "--time",
                    "20",
                    "--campaign",
                    campaign,
                ],
            ),
        );
        let o = cluster.softkin(&args, d);
        assert!(o.status.success(), "{:?}", text(&o));
    };
    // Both folders written by `fea slurm`: the same campaign.
    write("local");
    write("array");

    // Two local runners on the folder alone, one ccx thread each: what the array's tasks are.
    let local = [
        "fea",
        "--campaign",
        "local",
        "--jobs",
        "1",
        "--threads",
        "1",
        "--wait-locked",
    ];
    let t0 = Instant::now();
    let runners: Vec<Child> = (0..2).map(|_| spawn_softkin(&local, d)).collect();
    for r in runners {
        let o = r.wait_with_output().unwrap();
        assert!(o.status.success(), "local runner: {:?}", text(&o));
    }
    let local_s = t0.elapsed().as_secs_f64();
    let o = cluster.softkin(
        &[
            "fea",
            "collect",
            "--campaign",
            "local",
            "--output",
            "local.json",
        ],
        d,
    );
    assert!(o.status.success(), "{:?}", text(&o));
    // The array solves on the local campaign's mesh: gmsh 4.8's 3-D mesher (HXT) gives a few
    // elements more or fewer from run to run, which moves the tips by ~3e-5 m.
    copy_folder(&d.join("local/mesh"), &d.join("array/mesh"));

    // The same campaign as a 2-task array, one CPU per task, and its collect job.
    let t0 = Instant::now();
    let submit = cluster
        .command(d.join("array/slurm/submit.sh").to_str().unwrap())
        .output()
        .unwrap();
    let out = text(&submit).0;
    assert!(submit.status.success(), "{:?}", text(&submit));
    let id = |key: &str| {
        out.split(key)
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .unwrap_or_else(|| panic!("no `{key}` in {out}"))
            .to_owned()
    };
    let (array, collect) = (id("array job "), id("collect job "));
    cluster.wait_ended(&[&array], Duration::from_secs(600));
    let array_s = t0.elapsed().as_secs_f64();
    cluster.wait_ended(&[&collect], Duration::from_secs(120));
    let tasks = cluster.job_states(&array);
    assert_eq!(tasks.len(), 2, "{tasks:?}");
    for t in &tasks {
        assert_eq!(
            (t.0.as_str(), t.1.as_str()),
            ("COMPLETED", "0:0"),
            "{tasks:?}"
        );
    }
    assert_eq!(
        cluster.job_states(&collect),
        [("COMPLETED".to_owned(), "0:0".to_owned())],
        "{}",
        std::fs::read_to_string(d.join(format!("array/slurm/collect-{collect}.out")))
            .unwrap_or_default()
    );
    // Each task solved cases: the two runners shared the campaign.
    for i in 0..2 {
        let log =
            std::fs::read_to_string(d.join(format!("array/slurm/array-{array}_{i}.out"))).unwrap();
        assert!(log.contains(": Done in"), "task {i} solved no case: {log}");
    }

    let (want, got) = (
        samples(&d.join("local.json")),
        samples(&d.join("array.json")),
    );
    assert_eq!(want.len(), 4 * 4, "4 cases × 4 load fractions");
    assert_eq!(
        want.iter().map(|s| &s.0).collect::<Vec<_>>(),
        got.iter().map(|s| &s.0).collect::<Vec<_>>()
    );
    let worst = want
        .iter()
        .zip(&got)
        .map(|((id, a), (_, b))| max_difference(a, b, id))
        .fold(0.0, f64::max);
    assert!(
        worst <= 1e-9,
        "the array's samples differ from the local ones by {worst:e}"
    );
    eprintln!(
        "2-task array: {array_s:.1} s from submission to its end (on the local mesh); two \
         local runners: {local_s:.1} s, meshing included ({:.2}×); samples equal to {worst:e}",
        array_s / local_s
    );
}

/// The state of every case of a campaign folder: id → status.json's text.
fn statuses(campaign: &Path) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = std::fs::read_dir(campaign)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("case-"))
        .map(|e| {
            let s = std::fs::read_to_string(e.path().join("status.json")).unwrap_or_default();
            (e.file_name().to_string_lossy().into_owned(), s)
        })
        .collect();
    v.sort();
    v
}

fn state(status: &str) -> String {
    serde_json::from_str::<Value>(status).map_or("unreadable".into(), |v| {
        v["state"].as_str().unwrap_or("?").to_owned()
    })
}

#[test]
#[cfg_attr(
    fea_tools_missing,
    ignore = "gmsh/ccx were not on PATH when this test was built (apt-get install -y gmsh calculix-ccx)"
)]
#[cfg_attr(
    all(not(fea_tools_missing), slurm_missing),
    ignore = "Slurm and munge were not on PATH when this test was built (apt-get install -y slurm-wlm munge)"
)]
#[cfg_attr(
    all(not(fea_tools_missing), not(slurm_missing)),
    ignore = "slow tier: starts a Slurm cluster and runs gmsh and CalculiX (cargo test -- --ignored)"
)]
fn a_cancelled_array_resubmitted_solves_every_case_once() {
    let _one = ONE_CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    let Some(cluster) = cluster() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let slurm = with(
        &["fea", "slurm"],
        &with(
            DESIGN_OPTIONS,
            &[
                "--cases",
                "6",
                "--seed",
                "5",
                "--tasks",
                "2",
                "--time",
                "20",
                "--campaign",
                "c",
                "--submit",
            ],
        ),
    );
    let (array, collect) = submitted(&cluster.softkin(&slurm, d));
    let camp = d.join("c");
    // Mid-run: some cases done, each task solving one.
    let mid = wait_for(Duration::from_secs(300), || {
        let s = statuses(&camp);
        let count = |w: &str| s.iter().filter(|(_, t)| state(t) == w).count();
        count("done") >= 2 && count("running") == 2
    });
    assert!(
        mid.is_ok(),
        "never 2 done and 2 running: {:?}",
        statuses(&camp)
    );
    // Task 0 dies as on a node failure (SIGKILL), then the whole array is cancelled (SIGTERM).
    let o = cluster
        .run(
            "scancel",
            &["--signal=KILL", "--full", &format!("{array}_0")],
        )
        .unwrap();
    assert!(o.status.success(), "{:?}", text(&o));
    std::thread::sleep(Duration::from_millis(500));
    let o = cluster.run("scancel", &[&array]).unwrap();
    assert!(o.status.success(), "{:?}", text(&o));
    cluster.wait_ended(&[&array, &collect], Duration::from_secs(120));
    let before = statuses(&camp);
    let done_before: Vec<&(String, String)> =
        before.iter().filter(|(_, s)| state(s) == "done").collect();
    assert!(
        done_before.len() < 6,
        "the cancel came too late: every case was done ({before:?})"
    );

    // Resubmitted: the same command resumes the folder.
    let resubmitted = now_unix();
    let (array, collect) = submitted(&cluster.softkin(&slurm, d));
    cluster.wait_ended(&[&array, &collect], Duration::from_secs(600));
    assert_eq!(
        cluster.job_states(&collect),
        [("COMPLETED".to_owned(), "0:0".to_owned())],
        "{}",
        std::fs::read_to_string(camp.join(format!("slurm/collect-{collect}.out")))
            .unwrap_or_default()
    );
    let after = statuses(&camp);
    assert_eq!(after.len(), 6);
    for (id, s) in &after {
        assert_eq!(state(s), "done", "{id}: {s}");
        let lock = camp.join(id).join("lock");
        assert!(!lock.exists(), "{id}: a lock is left");
    }
    // Nothing solved twice: the cases done before the cancel are as they were.
    for (id, s) in &done_before {
        let now = &after.iter().find(|(a, _)| a == id).unwrap().1;
        assert_eq!(now, s, "{id} was solved again");
    }
    // Nothing lost: every other case was solved after the resubmission.
    for (id, s) in after
        .iter()
        .filter(|(id, _)| !done_before.iter().any(|(b, _)| b == id))
    {
        let started = serde_json::from_str::<Value>(s).unwrap()["started"]
            .as_f64()
            .unwrap();
        assert!(started >= resubmitted - 1.0, "{id} was not redone: {s}");
    }
    assert_eq!(samples(&d.join("c.json")).len(), 6 * 4);
}

fn now_unix() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}
