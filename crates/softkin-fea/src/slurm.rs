//! Campaigns on a Slurm cluster: a job array whose tasks are runners over one shared campaign
//! folder, and a collect job that merges the dataset when the array has ended.
//!
//! Each array task runs `softkin fea --campaign DIR --wait-locked`: a runner that takes the
//! cases no other runner holds (the case locks, [`CaseLock`](crate::CaseLock)), and when the
//! cases left are held by other tasks, waits for them — finished by their holder, or taken over
//! once their lock is stale (a task killed by `scancel`, a time limit, a requeue or a node
//! failure loses only its case in flight, which a live task or the next run redoes). The tasks
//! share by locks, not by `--shard`: a shard is a fixed share, so a task that dies would leave
//! its whole share unsolved and a fast task could not take a slow one's cases. The campaign's
//! design, mesh, settings and cases are those of the folder (`campaign.json`), written before
//! the array is submitted; a task passes only how to run (threads, time limits).

use std::fmt;
use std::path::{Path, PathBuf};

use crate::error::FeaError;

/// A Slurm time limit (`--time`), to the second.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct SlurmTime {
    seconds: u64,
}

impl SlurmTime {
    /// The most a time limit may be: 365 days.
    pub const MAX_SECONDS: u64 = 365 * 86_400;

    /// A time limit of `seconds` `[s]`, in (0, [`SlurmTime::MAX_SECONDS`]].
    pub fn from_seconds(seconds: u64) -> Result<SlurmTime, FeaError> {
        if seconds == 0 || seconds > Self::MAX_SECONDS {
            return Err(FeaError::invalid(
                "time",
                format!(
                    "{seconds} s is not a time limit; give one in (0 s, 365 days] (or none, for \
                     the partition's default)"
                ),
            ));
        }
        Ok(SlurmTime { seconds })
    }

    /// Parse a time as `sbatch --time` takes it: `MINUTES`, `MINUTES:SECONDS`,
    /// `HOURS:MINUTES:SECONDS`, `DAYS-HOURS`, `DAYS-HOURS:MINUTES` or
    /// `DAYS-HOURS:MINUTES:SECONDS`.
    ///
    /// ```
    /// use softkin_fea::SlurmTime;
    /// assert_eq!(SlurmTime::parse("90")?.seconds(), 5400);
    /// assert_eq!(SlurmTime::parse("1-12")?.seconds(), 36 * 3600);
    /// assert_eq!(SlurmTime::parse("2:00:30")?.to_string(), "02:00:30");
    /// assert!(SlurmTime::parse("2h").is_err());
    /// # Ok::<(), softkin_fea::FeaError>(())
    /// ```
    pub fn parse(text: &str) -> Result<SlurmTime, FeaError> {
        let bad = || {
            FeaError::invalid(
                "time",
                format!(
                    "`{text}` is not a Slurm time; give MINUTES, MINUTES:SECONDS, \
                     HOURS:MINUTES:SECONDS, DAYS-HOURS, DAYS-HOURS:MINUTES or \
                     DAYS-HOURS:MINUTES:SECONDS (e.g. 90, 4:00:00, 1-12)"
                ),
            )
        };
        let number = |s: &str| -> Result<u64, FeaError> {
            if s.is_empty() || s.len() > 9 || !s.bytes().all(|b| b.is_ascii_digit()) {
                return Err(bad());
            }
            s.parse().map_err(|_| bad())
        };
        let text_t = text.trim();
        let seconds = if let Some((days, rest)) = text_t.split_once('-') {
            let parts: Vec<&str> = rest.split(':').collect();
            let (h, m, s) = match parts.as_slice() {
                [h] => (number(h)?, 0, 0),
                [h, m] => (number(h)?, number(m)?, 0),
                [h, m, s] => (number(h)?, number(m)?, number(s)?),
                _ => return Err(bad()),
            };
            number(days)? * 86_400 + h * 3600 + m * 60 + s
        } else {
            let parts: Vec<&str> = text_t.split(':').collect();
            match parts.as_slice() {
                [m] => number(m)? * 60,
                [m, s] => number(m)? * 60 + number(s)?,
                [h, m, s] => number(h)? * 3600 + number(m)? * 60 + number(s)?,
                _ => return Err(bad()),
            }
        };
        SlurmTime::from_seconds(seconds)
    }

    /// The limit `[s]`.
    pub fn seconds(&self) -> u64 {
        self.seconds
    }
}

/// `HH:MM:SS`, or `D-HH:MM:SS` from a day on (what `sbatch --time` reads back).
impl fmt::Display for SlurmTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.seconds;
        let (d, h, m, s) = (s / 86_400, s / 3600 % 24, s / 60 % 60, s % 60);
        if d > 0 {
            write!(f, "{d}-{h:02}:{m:02}:{s:02}")
        } else {
            write!(f, "{h:02}:{m:02}:{s:02}")
        }
    }
}

/// The most tasks of one array.
pub const MAX_SLURM_TASKS: usize = 100_000;

/// The longest the collect job may run: merging a campaign takes seconds.
const COLLECT_TIME_S: u64 = 30 * 60;

/// The options `sbatch` takes that the scripts set themselves: given as an extra `#SBATCH`
/// line they would contradict them.
const SET_BY_THE_SCRIPTS: &[(&str, &str)] = &[
    ("--array", "--tasks"),
    ("-a", "--tasks"),
    ("--cpus-per-task", "--cpus-per-task"),
    ("-c", "--cpus-per-task"),
    ("--partition", "--partition"),
    ("-p", "--partition"),
    ("--time", "--time"),
    ("-t", "--time"),
    ("--ntasks", "one runner per array task"),
    ("-n", "one runner per array task"),
    ("--output", "the scripts' logs in CAMPAIGN/slurm/"),
    ("-o", "the scripts' logs in CAMPAIGN/slurm/"),
    ("--dependency", "the collect job's afterany"),
    ("-d", "the collect job's afterany"),
];

/// A campaign's Slurm jobs: the job array of runners and the collect job after it.
///
/// Paths must be absolute, on a file system every node sees at the same path, and free of
/// whitespace and quotes (`#SBATCH` lines cannot carry them). [`SlurmJob::check`] says what is
/// wrong, naming the field.
#[derive(Debug, Clone, PartialEq)]
pub struct SlurmJob {
    /// The campaign folder (already written: the tasks resume it).
    pub campaign: PathBuf,
    /// The `softkin` binary the jobs run.
    pub softkin: PathBuf,
    /// The dataset the collect job writes (`softkin fea collect --output`; outside the
    /// campaign folder).
    pub dataset: PathBuf,
    /// Array tasks (runners), in 1..=[`MAX_SLURM_TASKS`].
    pub tasks: usize,
    /// CPUs of each task (`--cpus-per-task`), ≥ 1; shared by the cases it solves at a time.
    pub cpus_per_task: usize,
    /// Cases each task solves at a time (`softkin fea --jobs`), in 1..=`cpus_per_task`; each
    /// ccx gets `cpus_per_task / jobs` threads.
    pub jobs: usize,
    /// The partition (`--partition`), or the cluster's default.
    pub partition: Option<String>,
    /// The array tasks' time limit (`--time`), or the partition's default. The collect job gets
    /// the smaller of it and 30 min.
    pub time: Option<SlurmTime>,
    /// More `#SBATCH` options for both jobs, one per line as `sbatch` takes them
    /// (`--account=proj`, `--mem=4G`, `--requeue`, `--qos=long`).
    pub sbatch: Vec<String>,
    /// The job name (`--job-name`; the collect job's is it with `-collect`).
    pub job_name: String,
    /// Wall-clock limit of one ccx run `[s]` (`softkin fea --timeout`).
    pub solve_timeout_s: Option<f64>,
    /// Stall limit of one ccx run `[s]` (`softkin fea --stall-timeout`).
    pub stall_timeout_s: Option<f64>,
    /// Redo the cases that failed before (`softkin fea --retry-failed`).
    pub retry_failed: bool,
}

/// Where [`SlurmJob::write`] put the scripts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmScripts {
    /// The job array (`CAMPAIGN/slurm/array.sbatch`).
    pub array: PathBuf,
    /// The collect job (`CAMPAIGN/slurm/collect.sbatch`).
    pub collect: PathBuf,
    /// Submits both (`CAMPAIGN/slurm/submit.sh`).
    pub submit: PathBuf,
}

impl SlurmJob {
    /// A job of `tasks` one-CPU runners over `campaign`, run by `softkin`, collecting into
    /// `CAMPAIGN.json` beside the folder; no partition, time limit or extra options.
    pub fn new(campaign: &Path, softkin: &Path, tasks: usize) -> SlurmJob {
        let name: String = campaign
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || "-_.".contains(*c))
            .collect();
        SlurmJob {
            campaign: campaign.to_path_buf(),
            softkin: softkin.to_path_buf(),
            dataset: PathBuf::from(format!("{}.json", campaign.display())),
            tasks,
            cpus_per_task: 1,
            jobs: 1,
            partition: None,
            time: None,
            sbatch: Vec::new(),
            job_name: if name.is_empty() {
                "softkin-fea".into()
            } else {
                format!("softkin-{name}")
            },
            solve_timeout_s: None,
            stall_timeout_s: None,
            retry_failed: false,
        }
    }

    /// Check every option; the error names the field and says what would be valid.
    pub fn check(&self) -> Result<(), FeaError> {
        for (field, p) in [
            ("campaign", &self.campaign),
            ("softkin", &self.softkin),
            ("dataset", &self.dataset),
        ] {
            check_path(field, p)?;
        }
        if self.tasks == 0 || self.tasks > MAX_SLURM_TASKS {
            return Err(FeaError::invalid(
                "tasks",
                format!("{} array tasks; give 1 to {MAX_SLURM_TASKS}", self.tasks),
            ));
        }
        if self.cpus_per_task == 0 || self.cpus_per_task > 4096 {
            return Err(FeaError::invalid(
                "cpus_per_task",
                format!("{} CPUs per task; give 1 to 4096", self.cpus_per_task),
            ));
        }
        if self.jobs == 0 || self.jobs > self.cpus_per_task {
            return Err(FeaError::invalid(
                "jobs",
                format!(
                    "{} cases at a time in a task of {} CPU(s); give 1 to {} (each case's ccx \
                     gets cpus-per-task / jobs threads)",
                    self.jobs, self.cpus_per_task, self.cpus_per_task
                ),
            ));
        }
        if let Some(p) = &self.partition {
            let ok = !p.is_empty()
                && p.chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.,".contains(c));
            if !ok {
                return Err(FeaError::invalid(
                    "partition",
                    format!(
                        "`{p}` is not a partition name (letters, digits, `-`, `_`, `.`; several \
                         separated by commas)"
                    ),
                ));
            }
        }
        for (i, line) in self.sbatch.iter().enumerate() {
            check_sbatch_line(i, line)?;
        }
        let name_ok = !self.job_name.is_empty()
            && self
                .job_name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c));
        if !name_ok {
            return Err(FeaError::invalid(
                "job_name",
                format!(
                    "`{}` is not a job name (letters, digits, `-`, `_`, `.`)",
                    self.job_name
                ),
            ));
        }
        for (field, v) in [
            ("timeout", self.solve_timeout_s),
            ("stall_timeout", self.stall_timeout_s),
        ] {
            if let Some(v) = v {
                crate::solve::check_timeout(field, v)?;
            }
        }
        Ok(())
    }

    /// The folder of the scripts and the jobs' logs: `CAMPAIGN/slurm/`.
    pub fn script_dir(&self) -> PathBuf {
        self.campaign.join("slurm")
    }

    /// The `#SBATCH` lines both jobs share: partition, the extra options.
    fn shared_lines(&self, out: &mut String) {
        if let Some(p) = &self.partition {
            out.push_str(&format!("#SBATCH --partition={p}\n"));
        }
        for line in &self.sbatch {
            out.push_str(&format!("#SBATCH {}\n", line.trim()));
        }
    }

    /// The job-array script: task i is a runner over the shared folder (`softkin fea
    /// --campaign DIR --wait-locked`), its ccx threads the task's CPUs over its jobs.
    pub fn array_script(&self) -> String {
        let mut s = String::from("#!/bin/bash\n");
        s.push_str(&format!(
            "# softkin FEA campaign {}: one runner per array task over the shared campaign\n\
             # folder; the tasks share its cases by their locks. Written by `softkin fea slurm`;\n\
             # {} submits it and the collect job after it.\n",
            self.campaign.display(),
            self.script_dir().join("submit.sh").display()
        ));
        s.push_str(&format!("#SBATCH --job-name={}\n", self.job_name));
        s.push_str(&format!("#SBATCH --array=0-{}\n", self.tasks - 1));
        s.push_str("#SBATCH --ntasks=1\n");
        s.push_str(&format!("#SBATCH --cpus-per-task={}\n", self.cpus_per_task));
        if let Some(t) = self.time {
            s.push_str(&format!("#SBATCH --time={t}\n"));
        }
        s.push_str(&format!(
            "#SBATCH --output={}\n",
            sbatch_pattern(&self.script_dir().join("array-%A_%a.out"))
        ));
        self.shared_lines(&mut s);
        s.push_str("set -eu\n");
        s.push_str(&format!(
            "# ccx threads of each case (OMP_NUM_THREADS, CCX_NPROC_*): the task's CPUs over the\n\
             # cases it solves at a time.\n\
             threads=$(( ${{SLURM_CPUS_PER_TASK:-{}}} / {} ))\n\
             if [ \"$threads\" -lt 1 ]; then threads=1; fi\n",
            self.cpus_per_task, self.jobs
        ));
        let mut cmd = format!(
            "exec {} fea --campaign {} --jobs {} --threads \"$threads\" --wait-locked",
            shell_quote(&self.softkin),
            shell_quote(&self.campaign),
            self.jobs
        );
        if let Some(t) = self.solve_timeout_s {
            cmd.push_str(&format!(" --timeout {t}"));
        }
        if let Some(t) = self.stall_timeout_s {
            cmd.push_str(&format!(" --stall-timeout {t}"));
        }
        if self.retry_failed {
            cmd.push_str(" --retry-failed");
        }
        s.push_str(&cmd);
        s.push('\n');
        s
    }

    /// The collect job's script: `softkin fea collect` into the dataset (exit status 3 when a
    /// case is unfinished or failed: the dataset is written either way).
    pub fn collect_script(&self) -> String {
        let mut s = String::from("#!/bin/bash\n");
        s.push_str(&format!(
            "# Merges the softkin FEA campaign {} into {} once its job array has ended.\n",
            self.campaign.display(),
            self.dataset.display()
        ));
        s.push_str(&format!("#SBATCH --job-name={}-collect\n", self.job_name));
        s.push_str("#SBATCH --ntasks=1\n#SBATCH --cpus-per-task=1\n");
        let collect_time = match self.time {
            Some(t) if t.seconds() < COLLECT_TIME_S => t,
            _ => SlurmTime {
                seconds: COLLECT_TIME_S,
            },
        };
        s.push_str(&format!("#SBATCH --time={collect_time}\n"));
        s.push_str(&format!(
            "#SBATCH --output={}\n",
            sbatch_pattern(&self.script_dir().join("collect-%j.out"))
        ));
        self.shared_lines(&mut s);
        s.push_str(&format!(
            "exec {} fea collect --campaign {} --output {}\n",
            shell_quote(&self.softkin),
            shell_quote(&self.campaign),
            shell_quote(&self.dataset)
        ));
        s
    }

    /// The submit script: `sbatch` the array, then the collect job with
    /// `--dependency=afterany:ARRAY` (it runs however the tasks ended); prints both job ids.
    pub fn submit_script(&self) -> String {
        let dir = self.script_dir();
        format!(
            "#!/bin/sh\n\
             # Submits the softkin FEA campaign {camp}: its job array, then the collect job,\n\
             # which runs once every array task has ended (afterany). Run it again to resume.\n\
             set -eu\n\
             array=$(sbatch --parsable {array})\n\
             array=${{array%%;*}}\n\
             collect=$(sbatch --parsable --dependency=afterany:\"$array\" {collect})\n\
             echo \"array job $array ({tasks} tasks), collect job ${{collect%%;*}}\"\n",
            camp = self.campaign.display(),
            array = shell_quote(&dir.join("array.sbatch")),
            collect = shell_quote(&dir.join("collect.sbatch")),
            tasks = self.tasks
        )
    }

    /// Check the job and write its three scripts into [`SlurmJob::script_dir`] (each whole or
    /// not at all; the submit script executable).
    pub fn write(&self) -> Result<SlurmScripts, FeaError> {
        self.check()?;
        let dir = self.script_dir();
        std::fs::create_dir_all(&dir).map_err(|e| FeaError::io(&dir, e))?;
        let scripts = SlurmScripts {
            array: dir.join("array.sbatch"),
            collect: dir.join("collect.sbatch"),
            submit: dir.join("submit.sh"),
        };
        for (path, text) in [
            (&scripts.array, self.array_script()),
            (&scripts.collect, self.collect_script()),
            (&scripts.submit, self.submit_script()),
        ] {
            softkin::files::write_atomic(path, text.as_bytes())
                .map_err(|e| FeaError::io(path, e))?;
            make_executable(path)?;
        }
        Ok(scripts)
    }
}

/// The job id `sbatch --parsable` printed (`ID` or `ID;CLUSTER`).
///
/// ```
/// assert_eq!(softkin_fea::parse_sbatch_job_id("4242\n"), Some("4242".into()));
/// assert_eq!(softkin_fea::parse_sbatch_job_id("17;hpc\n"), Some("17".into()));
/// assert_eq!(softkin_fea::parse_sbatch_job_id("sbatch: error"), None);
/// ```
pub fn parse_sbatch_job_id(stdout: &str) -> Option<String> {
    let id = stdout.trim().split(';').next()?.trim();
    (!id.is_empty() && id.bytes().all(|b| b.is_ascii_digit())).then(|| id.to_owned())
}

fn make_executable(path: &Path) -> Result<(), FeaError> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
            .map_err(|e| FeaError::io(path, e))?;
    }
    let _ = path;
    Ok(())
}

fn check_path(field: &str, p: &Path) -> Result<(), FeaError> {
    if !p.is_absolute() {
        return Err(FeaError::invalid(
            field,
            format!(
                "{} is not an absolute path (the jobs run in another folder, on other nodes)",
                p.display()
            ),
        ));
    }
    let text = p
        .to_str()
        .ok_or_else(|| FeaError::invalid(field, format!("{} is not valid UTF-8", p.display())))?;
    if text
        .chars()
        .any(|c| c.is_whitespace() || c.is_control() || "'\"\\".contains(c))
    {
        return Err(FeaError::invalid(
            field,
            format!(
                "{text} holds a space, quote or backslash, which #SBATCH lines cannot carry; \
                 choose a path without"
            ),
        ));
    }
    Ok(())
}

fn check_sbatch_line(i: usize, line: &str) -> Result<(), FeaError> {
    let field = format!("sbatch[{i}]");
    let l = line.trim();
    if !l.starts_with('-') || l.chars().any(|c| c.is_control()) {
        return Err(FeaError::invalid(
            field,
            format!(
                "`{line}` is not an sbatch option; give one per line as sbatch takes it \
                 (e.g. --account=proj, --mem=4G)"
            ),
        ));
    }
    let name = l.split(['=', ' ']).next().unwrap_or(l);
    // `-pdebug` is `-p debug`.
    let short = (name.len() > 2 && !name.starts_with("--")).then(|| &name[..2]);
    if let Some((_, instead)) = SET_BY_THE_SCRIPTS
        .iter()
        .find(|(o, _)| *o == name || Some(*o) == short)
    {
        return Err(FeaError::invalid(
            field,
            format!("`{line}`: the scripts set this option themselves; use {instead}"),
        ));
    }
    Ok(())
}

/// A path in single quotes for the shell (paths are checked free of quotes).
fn shell_quote(p: &Path) -> String {
    format!("'{}'", p.display())
}

/// A path as an `#SBATCH --output` pattern: a literal `%` doubled.
fn sbatch_pattern(p: &Path) -> String {
    let text = p.display().to_string();
    // The file name's own %A, %a, %j are Slurm's; the folders' % are literal.
    match text.rsplit_once('/') {
        Some((dir, name)) => format!("{}/{name}", dir.replace('%', "%%")),
        None => text,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job() -> SlurmJob {
        SlurmJob::new(Path::new("/scratch/camp"), Path::new("/opt/bin/softkin"), 4)
    }

    #[test]
    fn slurm_times_read_as_sbatch_reads_them() {
        for (text, s) in [
            ("1", 60),
            ("90", 5400),
            ("10:30", 630),
            ("2:00:00", 7200),
            ("1-0", 86_400),
            ("1-2:30", 86_400 + 2 * 3600 + 30 * 60),
            ("2-00:00:05", 2 * 86_400 + 5),
        ] {
            assert_eq!(SlurmTime::parse(text).unwrap().seconds(), s, "{text}");
        }
        for bad in [
            "",
            "0",
            "0:00",
            "2h",
            "-1",
            "1-",
            "1:2:3:4",
            "1-2:3:4:5",
            "a:b",
            "366-0",
        ] {
            let e = SlurmTime::parse(bad).expect_err(bad).to_string();
            assert!(e.starts_with("time: "), "{bad}: {e}");
        }
        assert_eq!(
            SlurmTime::parse("1-2:30").unwrap().to_string(),
            "1-02:30:00"
        );
        assert_eq!(SlurmTime::parse("45").unwrap().to_string(), "00:45:00");
    }

    #[test]
    fn the_array_script_runs_one_waiting_runner_per_task_with_the_tasks_cpus() {
        let mut j = job();
        j.cpus_per_task = 8;
        j.jobs = 2;
        j.partition = Some("long".into());
        j.time = Some(SlurmTime::parse("2-0").unwrap());
        j.sbatch = vec!["--account=proj".into(), "--requeue".into()];
        j.solve_timeout_s = Some(7200.0);
        j.retry_failed = true;
        j.check().unwrap();
        let s = j.array_script();
        for line in [
            "#!/bin/bash\n",
            "#SBATCH --job-name=softkin-camp\n",
            "#SBATCH --array=0-3\n",
            "#SBATCH --cpus-per-task=8\n",
            "#SBATCH --partition=long\n",
            "#SBATCH --time=2-00:00:00\n",
            "#SBATCH --output=/scratch/camp/slurm/array-%A_%a.out\n",
            "#SBATCH --account=proj\n",
            "#SBATCH --requeue\n",
            "threads=$(( ${SLURM_CPUS_PER_TASK:-8} / 2 ))\n",
            "exec '/opt/bin/softkin' fea --campaign '/scratch/camp' --jobs 2 --threads \
             \"$threads\" --wait-locked --timeout 7200 --retry-failed\n",
        ] {
            assert!(s.contains(line), "{line:?} not in\n{s}");
        }
        // Every #SBATCH line comes before the first command (sbatch stops reading there).
        let first_command = s.find("set -eu").unwrap();
        assert!(s.rfind("#SBATCH").unwrap() < first_command, "{s}");
        let c = j.collect_script();
        assert!(c.contains("#SBATCH --time=00:30:00\n"), "{c}");
        assert!(c.contains("#SBATCH --account=proj\n"), "{c}");
        assert!(
            c.contains(
                "exec '/opt/bin/softkin' fea collect --campaign '/scratch/camp' --output \
                 '/scratch/camp.json'\n"
            ),
            "{c}"
        );
        let sub = j.submit_script();
        assert!(
            sub.contains("--dependency=afterany:\"$array\" '/scratch/camp/slurm/collect.sbatch'"),
            "{sub}"
        );
    }

    #[test]
    fn bad_options_name_their_field() {
        type Change = Box<dyn Fn(&mut SlurmJob)>;
        let cases: Vec<(Change, &str)> = vec![
            (Box::new(|j| j.tasks = 0), "tasks: "),
            (Box::new(|j| j.cpus_per_task = 0), "cpus_per_task: "),
            (Box::new(|j| j.jobs = 2), "jobs: "),
            (
                Box::new(|j| j.partition = Some("a b".into())),
                "partition: ",
            ),
            (
                Box::new(|j| j.sbatch = vec!["account=x".into()]),
                "sbatch[0]: ",
            ),
            (
                Box::new(|j| j.sbatch = vec!["--ok".into(), "--array=1-9".into()]),
                "sbatch[1]: ",
            ),
            (
                Box::new(|j| j.sbatch = vec!["-pdebug".into()]),
                "use --partition",
            ),
            (
                Box::new(|j| j.sbatch = vec!["--x\n#SBATCH --y".into()]),
                "sbatch[0]: ",
            ),
            (Box::new(|j| j.campaign = "camp".into()), "campaign: "),
            (Box::new(|j| j.campaign = "/my camp".into()), "campaign: "),
            (Box::new(|j| j.solve_timeout_s = Some(-1.0)), "timeout: "),
        ];
        for (change, wanted) in cases {
            let mut j = job();
            change(&mut j);
            let e = j.check().expect_err(wanted).to_string();
            assert!(e.contains(wanted), "wanted {wanted:?}, got {e}");
        }
    }

    #[test]
    fn a_percent_in_a_folder_is_literal_in_the_log_pattern() {
        assert_eq!(
            sbatch_pattern(Path::new("/data/100%/slurm/array-%A_%a.out")),
            "/data/100%%/slurm/array-%A_%a.out"
        );
    }
}
