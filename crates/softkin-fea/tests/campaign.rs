//! Campaign bookkeeping with a fake solver: resume after a kill, shards, collect, failures.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use softkin::{Point3, Sample, Vector3};
use softkin_fea::{
    collect, latin_hypercube_cases, run_campaign, sample_id, Campaign, CaseOutcome, CaseRunner,
    CaseSpec, CaseState, FeaError, FeaLoad, FeaOptions, LimitPoint, LoadCase, LoadPoint,
    MeshSettings, Progress, Provenance, RunOptions, Shard,
};

/// A fake solver: a straight actuator that leans by the pressure; records the cases it ran;
/// can fail one case (limit point) and "die" (panic, like a killed process) on the n-th call.
struct Fake {
    calls: AtomicUsize,
    ran: Mutex<Vec<String>>,
    die_on_call: Option<usize>,
    limit_point: Option<String>,
}

impl Fake {
    fn new() -> Fake {
        Fake {
            calls: AtomicUsize::new(0),
            ran: Mutex::new(Vec::new()),
            die_on_call: None,
            limit_point: None,
        }
    }

    fn ran(&self) -> Vec<String> {
        let mut v = self.ran.lock().unwrap().clone();
        v.sort();
        v
    }
}

fn sample(id: &str, load: &LoadCase) -> Sample {
    let lean = load.pressure.first().copied().unwrap_or(0.0) * 1e-7;
    let paths = (0..3)
        .map(|k| {
            let phi = softkin_sim::path_angle(k, 3);
            (0..5)
                .map(|i| {
                    let z = 0.025 * i as f64;
                    Point3::new(0.0175 * phi.cos() - lean * z, 0.0175 * phi.sin(), z)
                })
                .collect()
        })
        .collect();
    let mut s = Sample::from_paths(id, paths);
    s.pressure = load.pressure.clone();
    s.gravity = Vector3::from(load.gravity);
    s
}

impl CaseRunner for Fake {
    fn run(
        &self,
        _c: &Campaign,
        case: &CaseSpec,
        dir: &Path,
        _threads: usize,
    ) -> Result<CaseOutcome, FeaError> {
        assert!(dir.ends_with(&case.id));
        let n = self.calls.fetch_add(1, Ordering::SeqCst) + 1;
        if self.die_on_call == Some(n) {
            panic!("killed while solving {}", case.id);
        }
        self.ran.lock().unwrap().push(case.id.clone());
        let fractions: &[f64] = if self.limit_point.as_deref() == Some(case.id.as_str()) {
            &[0.25, 0.5]
        } else {
            &[0.5, 1.0]
        };
        let points = fractions
            .iter()
            .map(|&f| LoadPoint {
                fraction: f,
                sample: sample(&sample_id(&case.id, f), &case.load.at_fraction(f)),
            })
            .collect();
        let reached = *fractions.last().unwrap();
        Ok(CaseOutcome {
            points,
            failure: (reached < 1.0).then(|| {
                format!(
                    "limit point near p = {:.2} kPa",
                    reached * case.load.pressure[0] / 1e3
                )
            }),
            limit: (reached < 1.0).then(|| LimitPoint {
                fraction: reached,
                upper_fraction: reached + 0.01,
                pressure: case.load.at_fraction(reached).pressure,
                upper_pressure: case.load.at_fraction(reached + 0.01).pressure,
            }),
            converged_fraction: reached,
            provenance: Provenance {
                increments: 10,
                ccx_version: "fake".into(),
                ..Provenance::default()
            },
        })
    }
}

/// A solver that always runs out of time (the campaign's time limit).
struct Broken;

impl CaseRunner for Broken {
    fn run(
        &self,
        c: &Campaign,
        _: &CaseSpec,
        dir: &Path,
        _: usize,
    ) -> Result<CaseOutcome, FeaError> {
        Err(FeaError::Timeout {
            tool: "ccx",
            limit_s: c.options.solve_timeout_s.unwrap_or(3600.0),
            dir: dir.to_path_buf(),
        })
    }
}

/// `n` Latin-hypercube cases up to 200 mbar, gravity −y.
fn cases(n: usize) -> Vec<LoadCase> {
    latin_hypercube_cases(
        n,
        &[(0.0, 2e4), (0.0, 2e4), (0.0, 2e4)],
        [0.0, -9.81, 0.0],
        1,
    )
    .unwrap()
}

fn setup(dir: &Path, n: usize) -> Campaign {
    let design = softkin_sim::thick_walls_design();
    let cases = cases(n);
    Campaign::create_or_resume(
        dir,
        &design,
        &MeshSettings::from_design(&design, 3),
        &FeaOptions::default(),
        &cases,
    )
    .unwrap()
}

fn one_job() -> RunOptions {
    RunOptions {
        jobs: 1,
        threads: 1,
        shard: Shard::ALL,
        retry_failed: false,
        wait_for_locked: false,
    }
}

#[test]
fn a_killed_campaign_resumes_without_recomputing_finished_cases() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 4);
    // First run: case-0001 finishes, then the process "dies" while solving case-0002.
    let dying = Fake {
        die_on_call: Some(2),
        ..Fake::new()
    };
    let killed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_campaign(&campaign, &dying, &one_job(), &|_| {})
    }));
    assert!(killed.is_err(), "the fake solver died");
    assert_eq!(dying.ran(), ["case-0001"]);
    assert_eq!(campaign.status("case-0001").unwrap().state, CaseState::Done);
    assert_eq!(
        campaign.status("case-0002").unwrap().state,
        CaseState::Running,
        "left running"
    );
    assert_eq!(
        campaign.status("case-0003").unwrap().state,
        CaseState::Pending
    );

    // The same command again (create_or_resume on the same folder with the same inputs).
    let campaign = setup(dir.path(), 4);
    let fresh = Fake::new();
    let events = Mutex::new(Vec::new());
    let summary = run_campaign(&campaign, &fresh, &one_job(), &|p| {
        events.lock().unwrap().push(p.clone())
    })
    .unwrap();
    assert_eq!(
        fresh.ran(),
        ["case-0002", "case-0003", "case-0004"],
        "case-0001 is not recomputed"
    );
    assert_eq!((summary.skipped, summary.done, summary.failed), (1, 3, 0));
    let events = events.into_inner().unwrap();
    assert_eq!(
        events[0],
        Progress::Started {
            total: 4,
            to_run: 3
        }
    );
    assert!(matches!(
        events.last(),
        Some(Progress::CaseFinished {
            finished: 3,
            to_run: 3,
            ..
        })
    ));
    let ds = collect(dir.path()).unwrap();
    assert_eq!(ds.samples.len(), 8);
    assert!(ds.failed.is_empty());
    assert_eq!(
        ds.source.to_value()["unfinished"].as_array().unwrap().len(),
        0
    );
}

#[test]
fn shards_split_the_cases_and_collect_merges_them() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 5);
    let runners: Vec<Fake> = (0..2).map(|_| Fake::new()).collect();
    let shard = |i| RunOptions {
        jobs: 2,
        threads: 1,
        shard: Shard { index: i, count: 2 },
        retry_failed: false,
        wait_for_locked: false,
    };
    run_campaign(&campaign, &runners[1], &shard(1), &|_| {}).unwrap();
    assert_eq!(runners[1].ran(), ["case-0002", "case-0004"]);
    let partial = collect(dir.path()).unwrap();
    assert_eq!(partial.samples.len(), 4);
    assert_eq!(
        partial.source.to_value()["unfinished"],
        serde_json::json!(["case-0001", "case-0003", "case-0005"])
    );
    run_campaign(&campaign, &runners[0], &shard(0), &|_| {}).unwrap();
    assert_eq!(runners[0].ran(), ["case-0001", "case-0003", "case-0005"]);
    let ds = collect(dir.path()).unwrap();
    assert_eq!(ds.samples.len(), 10);
    let mut ids: Vec<&str> = ds.samples.iter().map(|s| s.id.as_str()).collect();
    ids.dedup();
    assert_eq!(ids.len(), 10, "unique sample ids");
    // The dataset round-trips through the softkin-dataset format.
    let back = softkin::Dataset::from_json_str(&ds.to_json_string()).unwrap();
    assert!(back.rejected.is_empty());
    assert_eq!(back.dataset.samples.len(), 10);
}

#[test]
fn limit_points_are_a_state_of_their_own_and_kept_out_of_the_full_load_samples() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 3);
    let fake = Fake {
        limit_point: Some("case-0002".into()),
        ..Fake::new()
    };
    let summary = run_campaign(&campaign, &fake, &one_job(), &|_| {}).unwrap();
    assert_eq!((summary.done, summary.limit, summary.failed), (2, 1, 0));
    let status = campaign.status("case-0002").unwrap();
    assert_eq!(status.state, CaseState::Limit);
    assert!(status
        .reason
        .as_deref()
        .unwrap()
        .starts_with("limit point near p ="));
    let limit = status.limit.as_ref().expect("the limit point is recorded");
    assert_eq!(limit.fraction, 0.5);
    let p = &campaign.cases[1].load.pressure;
    assert!((limit.pressure[0] - 0.5 * p[0]).abs() <= 1e-9 * p[0]);
    assert!(limit.upper_pressure[0] > limit.pressure[0] || p[0] == 0.0);
    let ds = collect(dir.path()).unwrap();
    assert_eq!(ds.failed.len(), 1);
    assert_eq!(ds.failed[0].id, "case-0002");
    let ds_source = ds.source.to_value();
    let limits = ds_source["limits"].as_array().unwrap();
    assert_eq!(limits.len(), 1);
    assert_eq!(limits[0]["id"], "case-0002");
    assert_eq!(limits[0]["fraction"][0], 0.5);
    assert!(
        ds.samples.iter().all(|s| s.id != "case-0002"),
        "no full-load sample of a failed case"
    );
    assert!(
        ds.samples.iter().any(|s| s.id == "case-0002@0.50"),
        "its converged points are kept"
    );
    // A failed case is finished: a rerun does not retry it.
    let again = Fake::new();
    run_campaign(&campaign, &again, &one_job(), &|_| {}).unwrap();
    assert!(again.ran().is_empty());
}

#[test]
fn a_folder_with_another_campaign_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path(), 3);
    let design = softkin_sim::thick_walls_design();
    let other = vec![LoadCase::pressures(vec![1.0, 2.0, 3.0])];
    let err = Campaign::create_or_resume(
        dir.path(),
        &design,
        &MeshSettings::from_design(&design, 3),
        &FeaOptions::default(),
        &other,
    )
    .unwrap_err();
    assert!(err.to_string().contains("load cases differ"), "{err}");
    // The same physics under another name, with a calibration: the same campaign, resumed.
    let cases = cases(3);
    let mut renamed = design.clone();
    renamed.name = "thick walls, recalibrated".into();
    renamed.calibration = Some(softkin_sim::Calibration {
        bending_stiffness: 1.2,
        ..softkin_sim::Calibration::identity()
    });
    let mesh = MeshSettings::from_design(&design, 3);
    let resumed =
        Campaign::create_or_resume(dir.path(), &renamed, &mesh, &FeaOptions::default(), &cases);
    assert!(
        resumed.is_ok(),
        "{:?}",
        resumed.err().map(|e| e.to_string())
    );
    let mut longer = design.clone();
    longer.length *= 1.01;
    let err =
        Campaign::create_or_resume(dir.path(), &longer, &mesh, &FeaOptions::default(), &cases)
            .unwrap_err();
    assert!(err.to_string().contains("its design differs"), "{err}");
    // Wrong number of pressures names the case.
    let dir2 = tempfile::tempdir().unwrap();
    let bad = vec![LoadCase::pressures(vec![1.0])];
    let err = Campaign::create_or_resume(
        dir2.path(),
        &design,
        &MeshSettings::from_design(&design, 3),
        &FeaOptions::default(),
        &bad,
    )
    .unwrap_err();
    assert!(err.to_string().contains("case-0001.pressure"), "{err}");
}

#[test]
fn a_runner_error_is_a_failed_case_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 1);
    let s = run_campaign(&campaign, &Broken, &one_job(), &|_| {}).unwrap();
    assert_eq!(s.failed, 1);
    let ds = collect(dir.path()).unwrap();
    assert!(
        ds.failed[0].reason.contains("wall-clock limit"),
        "{}",
        ds.failed[0].reason
    );
}

#[test]
fn failed_cases_are_redone_only_with_retry_failed_and_a_resume_takes_the_new_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 3);
    let s = run_campaign(&campaign, &Broken, &one_job(), &|_| {}).unwrap();
    assert_eq!(s.failed, 3);
    // A plain resume leaves them; --retry-failed redoes them, with the resumed run's timeout.
    let fake = Fake::new();
    let s = run_campaign(&campaign, &fake, &one_job(), &|_| {}).unwrap();
    assert_eq!((s.skipped, fake.ran().len()), (3, 0));
    let design = softkin_sim::thick_walls_design();
    let longer = FeaOptions {
        solve_timeout_s: Some(7200.0),
        ..FeaOptions::default()
    };
    let resumed = Campaign::create_or_resume(
        dir.path(),
        &design,
        &MeshSettings::from_design(&design, 3),
        &longer,
        &campaign
            .cases
            .iter()
            .map(|c| c.load.clone())
            .collect::<Vec<_>>(),
    )
    .unwrap();
    assert_eq!(resumed.options.solve_timeout_s, Some(7200.0));
    let retry = RunOptions {
        retry_failed: true,
        ..one_job()
    };
    let s = run_campaign(&resumed, &fake, &retry, &|_| {}).unwrap();
    assert_eq!((s.done, s.failed, s.skipped), (3, 0, 0));
    assert_eq!(fake.ran(), ["case-0001", "case-0002", "case-0003"]);
}

#[test]
fn a_corrupt_case_is_redone_on_resume_and_skipped_by_collect() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 4);
    run_campaign(&campaign, &Fake::new(), &one_job(), &|_| {}).unwrap();
    // Truncate one case's samples, garble another's status.
    let samples = dir.path().join("case-0002").join("samples.json");
    let text = std::fs::read_to_string(&samples).unwrap();
    std::fs::write(&samples, &text[..text.len() / 2]).unwrap();
    std::fs::write(
        dir.path().join("case-0003").join("status.json"),
        "{ not json",
    )
    .unwrap();
    let ds = collect(dir.path()).unwrap();
    assert_eq!(ds.samples.len(), 4, "the two sound cases' samples");
    let ds_source = ds.source.to_value();
    let corrupt: Vec<&str> = ds_source["corrupt"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["id"].as_str().unwrap())
        .collect();
    assert_eq!(corrupt, ["case-0002", "case-0003"]);
    assert!(
        ds.source.to_value()["corrupt"][0]["reason"]
            .as_str()
            .unwrap()
            .contains("samples.json"),
        "{}",
        ds.source.to_value()["corrupt"]
    );
    assert_eq!(ds.source.to_value()["counts"]["done"], 2);
    assert_eq!(ds.source.to_value()["counts"]["corrupt"], 2);
    let fake = Fake::new();
    let s = run_campaign(&campaign, &fake, &one_job(), &|_| {}).unwrap();
    assert_eq!(fake.ran(), ["case-0002", "case-0003"]);
    assert_eq!((s.done, s.skipped), (2, 2));
    let ds = collect(dir.path()).unwrap();
    assert_eq!(
        (
            ds.samples.len(),
            ds.source.to_value()["counts"]["done"].as_u64()
        ),
        (8, Some(4))
    );
}

#[test]
fn a_locked_case_is_left_to_its_holder_and_a_stale_lock_is_taken_over() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 3);
    // A live holder (this very process, just now) keeps case-0002 from a second runner.
    let held = campaign.lock_case("case-0002").unwrap();
    let e = campaign
        .lock_case("case-0002")
        .err()
        .expect("a second lock is refused");
    assert!(
        e.to_string()
            .contains(&format!("process {}", std::process::id())),
        "{e}"
    );
    let fake = Fake::new();
    let s = run_campaign(&campaign, &fake, &one_job(), &|_| {}).unwrap();
    assert_eq!(fake.ran(), ["case-0001", "case-0003"]);
    assert_eq!(s.locked.len(), 1, "{s:?}");
    assert!(s.locked[0].starts_with("case-0002"), "{:?}", s.locked);
    drop(held);
    assert!(!dir.path().join("case-0002").join("lock").exists());
    // A lock left by a process that is gone (a SIGKILLed runner) is stale.
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_owned())
        .unwrap_or_else(|_| "unknown".into());
    std::fs::write(
        dir.path().join("case-0002").join("lock"),
        format!("{{\"pid\": 4000000, \"host\": \"{host}\", \"started\": 1e12}}"),
    )
    .unwrap();
    let s = run_campaign(&campaign, &fake, &one_job(), &|_| {}).unwrap();
    assert_eq!((s.done, s.locked.len()), (1, 0), "{s:?}");
    assert!(!dir.path().join("case-0002").join("lock").exists());

    // By heartbeat: a lock its holder touched recently is live whatever its start (a long
    // solve on another host); one not touched for LOCK_STALE_S is stale even when its pid
    // lives (a pid reused) or it is another host's.
    let lock = dir.path().join("case-0003").join("lock");
    let write_lock = |host: &str, touched_ago: f64| {
        std::fs::write(
            &lock,
            format!(
                "{{\"pid\": {}, \"host\": \"{host}\", \"started\": 1.0}}",
                std::process::id()
            ),
        )
        .unwrap();
        let t = std::time::SystemTime::now() - std::time::Duration::from_secs_f64(touched_ago);
        std::fs::File::options()
            .append(true)
            .open(&lock)
            .unwrap()
            .set_modified(t)
            .unwrap();
    };
    write_lock("elsewhere", 0.5 * softkin_fea::LOCK_STALE_S);
    let e = campaign.lock_case("case-0003").err().expect("a fresh lock");
    assert!(e.to_string().contains("on elsewhere"), "{e}");
    for host in [host.as_str(), "elsewhere"] {
        write_lock(host, 1.5 * softkin_fea::LOCK_STALE_S);
        let taken = campaign.lock_case("case-0003");
        assert!(
            taken.is_ok(),
            "{host}: {:?}",
            taken.err().map(|e| e.to_string())
        );
        drop(taken);
        assert!(!lock.exists());
    }
}

#[test]
fn stale_private_mesh_folders_are_removed_and_fresh_ones_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    for name in ["mesh.tmp4242", "mesh.tmp77", "mesh.tmpx", "mesh"] {
        std::fs::create_dir(d.join(name)).unwrap();
        std::fs::write(d.join(name).join("mesh.geo"), "//").unwrap();
    }
    // Nothing is older than an hour: all kept.
    let hour = std::time::Duration::from_secs(3600);
    assert!(softkin_fea::remove_stale_mesh_folders(d, hour).is_empty());
    // Older than no time at all: the two private folders go, the rest stays.
    std::thread::sleep(std::time::Duration::from_millis(20));
    let mut gone = softkin_fea::remove_stale_mesh_folders(d, std::time::Duration::ZERO);
    gone.sort();
    assert_eq!(gone, vec![d.join("mesh.tmp4242"), d.join("mesh.tmp77")]);
    assert!(d.join("mesh").is_dir() && d.join("mesh.tmpx").is_dir());
    assert!(!d.join("mesh.tmp77").exists());
}

/// A campaign whose ramp writes the two load levels the fake solver returns (0.5 and 1).
fn setup_two_levels(dir: &Path, n: usize) -> Campaign {
    let design = softkin_sim::thick_walls_design();
    let cases = cases(n);
    let mut options = FeaOptions::default();
    options.step.load_fractions = vec![0.5, 1.0];
    Campaign::create_or_resume(
        dir,
        &design,
        &MeshSettings::from_design(&design, 3),
        &options,
        &cases,
    )
    .unwrap()
}

/// A runner that, while it solves the first case, lets a second runner on the same folder
/// solve all the others (it takes two cases while this one solves one).
struct Overtaken<'a> {
    me: Fake,
    other: &'a Fake,
}

impl CaseRunner for Overtaken<'_> {
    fn run(
        &self,
        c: &Campaign,
        case: &CaseSpec,
        dir: &Path,
        threads: usize,
    ) -> Result<CaseOutcome, FeaError> {
        if self.me.calls.load(Ordering::SeqCst) == 0 {
            // On a thread of its own, as another process would be (a rayon worker waiting on
            // a nested pool would steal this run's next cases meanwhile).
            let s = std::thread::scope(|t| {
                t.spawn(|| run_campaign(c, self.other, &one_job(), &|_| {}).unwrap())
                    .join()
                    .unwrap()
            });
            assert_eq!(s.locked.len(), 1, "the first case is this runner's: {s:?}");
        }
        self.me.run(c, case, dir, threads)
    }
}

#[test]
fn a_case_another_runner_finished_meanwhile_is_not_solved_again() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 3);
    let other = Fake::new();
    let first = Overtaken {
        me: Fake::new(),
        other: &other,
    };
    let s = run_campaign(&campaign, &first, &one_job(), &|_| {}).unwrap();
    assert_eq!(other.ran(), ["case-0002", "case-0003"]);
    assert_eq!(
        first.me.ran(),
        ["case-0001"],
        "its to-do list still held case-0002 and -0003, finished by the other runner"
    );
    assert_eq!((s.done, s.skipped, s.failed), (1, 2, 0), "{s:?}");
    assert_eq!(collect(dir.path()).unwrap().samples.len(), 6);
}

#[test]
fn a_lost_campaign_folder_resumes_from_its_collected_dataset() {
    // The first folder solves half the cases, is collected, and is lost.
    let first = tempfile::tempdir().unwrap();
    let campaign = setup_two_levels(first.path(), 4);
    let half = RunOptions {
        shard: Shard { index: 0, count: 2 },
        ..one_job()
    };
    run_campaign(&campaign, &Fake::new(), &half, &|_| {}).unwrap();
    let shard = collect(first.path()).unwrap();
    assert_eq!(shard.samples.len(), 4);
    drop(first);

    // A new folder of the same campaign takes the solved cases and solves only the rest.
    let second = tempfile::tempdir().unwrap();
    let campaign = setup_two_levels(second.path(), 4);
    let s = campaign.import(&shard, "shard.json").unwrap();
    assert_eq!(s.imported, ["case-0001", "case-0003"]);
    assert!(s.kept.is_empty() && s.locked.is_empty(), "{s:?}");
    let status = campaign.status("case-0001").unwrap();
    assert_eq!(status.state, CaseState::Done);
    assert_eq!(status.imported_from.as_deref(), Some("shard.json"));
    assert_eq!(status.provenance.unwrap().ccx_version, "fake");
    let fake = Fake::new();
    let run = run_campaign(&campaign, &fake, &one_job(), &|_| {}).unwrap();
    assert_eq!(fake.ran(), ["case-0002", "case-0004"]);
    assert_eq!((run.done, run.skipped), (2, 2));

    // The merged dataset holds the imported samples unchanged and says where they came from.
    let all = collect(second.path()).unwrap();
    assert_eq!(all.samples.len(), 8);
    assert_eq!(all.source.to_value()["counts"]["done"], 4);
    for s in &shard.samples {
        let merged = all.samples.iter().find(|m| m.id == s.id).unwrap();
        assert_eq!(merged, s, "{}", s.id);
    }
    let all_source = all.source.to_value();
    let cases = all_source["cases"].as_array().unwrap();
    assert_eq!(cases[0]["imported_from"], "shard.json");
    assert_eq!(cases[0]["increments"], 10);
    assert!(cases[1].get("imported_from").is_none(), "{}", cases[1]);

    // Importing again changes nothing: the cases are this folder's now.
    let again = campaign.import(&shard, "shard.json").unwrap();
    assert!(again.imported.is_empty());
    assert_eq!(again.kept, ["case-0001", "case-0003"]);
    // ... and a case a live runner holds is left to it.
    let fresh = tempfile::tempdir().unwrap();
    let campaign = setup_two_levels(fresh.path(), 4);
    let held = campaign.lock_case("case-0003").unwrap();
    let s = campaign.import(&shard, "shard.json").unwrap();
    assert_eq!(
        (s.imported, s.locked),
        (vec!["case-0001".to_owned()], vec!["case-0003".to_owned()])
    );
    drop(held);
}

#[test]
fn a_dataset_of_another_campaign_is_refused_and_nothing_imported() {
    let first = tempfile::tempdir().unwrap();
    let campaign = setup_two_levels(first.path(), 3);
    run_campaign(&campaign, &Fake::new(), &one_job(), &|_| {}).unwrap();
    let shard = collect(first.path()).unwrap();
    let target = tempfile::tempdir().unwrap();
    let campaign = setup_two_levels(target.path(), 3);

    let refused = |ds: &softkin::Dataset, words: &str| {
        let e = campaign
            .import(ds, "old.json")
            .err()
            .unwrap_or_else(|| panic!("accepted a dataset that should fail with `{words}`"));
        let text = e.to_string();
        assert!(text.contains("old.json") && text.contains(words), "{text}");
        for c in &campaign.cases {
            let s = campaign.status(&c.id).unwrap();
            assert_eq!(
                s.state,
                CaseState::Pending,
                "{}: written by a refused import",
                c.id
            );
        }
    };
    let mut other = shard.clone();
    {
        let mut v = other.source.to_value();
        v["design_hash"] = serde_json::json!("fnv1a64:0000000000000000");
        other.source = v.into();
    }
    refused(&other, "another design");
    let mut other = shard.clone();
    {
        let mut v = other.source.to_value();
        v["mesh"]["size"] = serde_json::json!(0.008);
        other.source = v.into();
    }
    refused(&other, "another mesh");
    let mut other = shard.clone();
    {
        let mut v = other.source.to_value();
        v["load_fractions"] = serde_json::json!([0.25, 0.5, 0.75, 1.0]);
        other.source = v.into();
    }
    refused(&other, "load fractions");
    let mut other = shard.clone();
    {
        let mut v = other.source.to_value();
        v["step"]["max_increment"] = serde_json::json!(0.025);
        other.source = v.into();
    }
    refused(&other, "other load steps");
    let mut other = shard.clone();
    let last = other
        .samples
        .iter()
        .position(|s| s.id == "case-0002")
        .unwrap();
    other.samples[last].pressure[0] += 100.0;
    refused(&other, "case `case-0002` was solved at p");
    let mut other = shard.clone();
    other.samples.retain(|s| s.id != "case-0003");
    refused(&other, "full-load sample `case-0003` is missing");
    let mut other = shard.clone();
    other.samples.retain(|s| s.id != "case-0003@0.50");
    refused(&other, "case `case-0003` has 1 samples");
    // A case the campaign does not have (a dataset of a longer campaign).
    let mut other = shard.clone();
    for smp in other.samples.iter_mut() {
        smp.id = smp.id.replace("case-0003", "case-0009");
    }
    {
        let mut v = other.source.to_value();
        v["cases"][2]["id"] = serde_json::json!("case-0009");
        other.source = v.into();
    }
    refused(
        &other,
        "`case-0009` is not a case of this campaign (3 cases",
    );
    let mut sim = shard.clone();
    sim.source = serde_json::json!({ "kind": "simulator" }).into();
    refused(&sim, "not a collected FEA campaign");
}

#[test]
fn collect_tells_a_case_being_solved_from_an_interrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 2);
    let dying = Fake {
        die_on_call: Some(2),
        ..Fake::new()
    };
    let killed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_campaign(&campaign, &dying, &one_job(), &|_| {})
    }));
    assert!(killed.is_err());
    let counts = |c: &Campaign| collect(&c.dir).unwrap().source.to_value()["counts"].clone();
    assert_eq!(counts(&campaign)["interrupted"], 1, "{}", counts(&campaign));
    assert_eq!(counts(&campaign)["running"], 0);
    // A runner (this process) holds it now: it is being solved, not interrupted.
    let held = campaign.lock_case("case-0002").unwrap();
    assert!(campaign.is_being_solved("case-0002"));
    assert_eq!(counts(&campaign)["running"], 1, "{}", counts(&campaign));
    assert_eq!(counts(&campaign)["interrupted"], 0);
    drop(held);
    assert!(!campaign.is_being_solved("case-0002"));
}

#[test]
fn a_lost_case_file_costs_its_case_only() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 3);
    let fake = Fake::new();
    run_campaign(&campaign, &fake, &one_job(), &|_| {}).unwrap();
    // case-0002's case.json lost, case-0003's garbled: the campaign still opens and collects
    // case-0001, the other two are corrupt (skipped) with the reason.
    std::fs::remove_file(dir.path().join("case-0002/case.json")).unwrap();
    std::fs::write(dir.path().join("case-0003/case.json"), "{\"id\": 3").unwrap();
    let d = collect(dir.path()).unwrap();
    assert_eq!(d.source.to_value()["counts"]["done"], 1, "{}", d.source);
    assert_eq!(d.source.to_value()["counts"]["corrupt"], 2, "{}", d.source);
    let d_source = d.source.to_value();
    let corrupt = d_source["corrupt"].to_string();
    assert!(
        corrupt.contains("case-0002/case.json") && corrupt.contains("rerun the campaign's command"),
        "{corrupt}"
    );
    // The campaign's own command resumes it: the two are rewritten and solved again, nothing
    // else.
    let resumed = setup(dir.path(), 3);
    assert!(resumed.unreadable.is_empty());
    assert_eq!(resumed.cases, campaign.cases);
    let again = Fake::new();
    run_campaign(&resumed, &again, &one_job(), &|_| {}).unwrap();
    assert_eq!(again.ran(), ["case-0002", "case-0003"]);
    let d = collect(dir.path()).unwrap();
    assert_eq!(d.source.to_value()["counts"]["done"], 3, "{}", d.source);
    // Another command is still another campaign.
    std::fs::remove_file(dir.path().join("case-0002/case.json")).unwrap();
    let design = softkin_sim::thick_walls_design();
    let Err(e) = Campaign::create_or_resume(
        dir.path(),
        &design,
        &MeshSettings::from_design(&design, 3),
        &FeaOptions::default(),
        &cases(4),
    ) else {
        panic!("another campaign was resumed");
    };
    assert!(e.to_string().contains("load cases differ"), "{e}");
}

#[test]
fn a_case_holding_another_cases_samples_is_corrupt() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 2);
    run_campaign(&campaign, &Fake::new(), &one_job(), &|_| {}).unwrap();
    let other = std::fs::read(dir.path().join("case-0001/samples.json")).unwrap();
    std::fs::write(dir.path().join("case-0002/samples.json"), other).unwrap();
    let d = collect(dir.path()).unwrap();
    assert_eq!(d.source.to_value()["counts"]["done"], 1, "{}", d.source);
    let d_source = d.source.to_value();
    let corrupt = d_source["corrupt"].to_string();
    assert!(corrupt.contains("which is not of case-0002"), "{corrupt}");
}

#[test]
fn a_waiting_runner_solves_the_cases_others_held_once_they_let_go() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = setup(dir.path(), 3);
    // Another runner (here: this process, from the test) holds case-0002 and case-0003.
    let held2 = campaign.lock_case("case-0002").unwrap();
    let held3 = campaign.lock_case("case-0003").unwrap();
    let fake = Fake::new();
    let waited = Mutex::new(Vec::new());
    let wait = RunOptions {
        wait_for_locked: true,
        ..one_job()
    };
    let s = std::thread::scope(|scope| {
        let run = scope.spawn(|| {
            run_campaign(&campaign, &fake, &wait, &|p| {
                if let Progress::Waiting { ids } = p {
                    waited.lock().unwrap().push(ids.clone());
                }
            })
        });
        // Until its holders let go, the runner waits for both.
        while waited.lock().unwrap().is_empty() {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert_eq!(waited.lock().unwrap()[0], ["case-0002", "case-0003"]);
        // The holder of case-0002 finishes it; the holder of case-0003 dies (its lock is
        // released unsolved, as a killed runner's goes stale).
        std::fs::write(
            dir.path().join("case-0002/status.json"),
            r#"{"state": "done", "samples": 0}"#,
        )
        .unwrap();
        drop(held2);
        drop(held3);
        run.join().unwrap()
    })
    .unwrap();
    assert_eq!(
        fake.ran(),
        ["case-0001", "case-0003"],
        "case-0002 was finished by its holder: not solved again"
    );
    assert!(s.locked.is_empty(), "{s:?}");
    assert_eq!((s.done, s.skipped), (2, 1), "{s:?}");
}

#[test]
fn a_case_whose_load_is_unknown_is_not_solved_from_an_opened_folder() {
    let dir = tempfile::tempdir().unwrap();
    setup(dir.path(), 3);
    std::fs::write(dir.path().join("case-0002/case.json"), "{garbled").unwrap();
    let opened = Campaign::open(dir.path()).unwrap();
    assert!(opened.is_unreadable("case-0002"));
    let fake = Fake::new();
    let s = run_campaign(&opened, &fake, &one_job(), &|_| {}).unwrap();
    assert_eq!(fake.ran(), ["case-0001", "case-0003"]);
    assert_eq!(s.unreadable, ["case-0002"]);
    assert_eq!((s.done, s.skipped), (2, 0), "{s:?}");
}
