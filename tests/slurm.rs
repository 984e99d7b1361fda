//! PBT on a real Slurm: a one-node cluster (munged, slurmctld, slurmd from Debian's `munge` and
//! `slurm-wlm`, installed if missing) started in a temporary folder, the project's
//! `scripts/pbt/slurm.sbatch` submitted as a 4-member job array (2 at a time), one member requeued
//! with `scontrol requeue`, one stopped by Slurm's time-limit warning (it requeues itself), and
//! everything stopped by pid afterwards. See README, "Population-based training on a cluster".
//! Then `zoo compare --slurm` on the smoke spec (see [`compare_on_slurm_gives_the_local_report`]).
//!
//! Needs root (it starts daemons and may `apt-get install`): without it the test is skipped with
//! a message, except under `CI=true`, where it fails. The whole test is bounded by [`DEADLINE`].
//! Run in release: `cargo test --release --test slurm -- --nocapture`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use zoo_core::pbt::{Record, all_records, member_run_dir, read_history};

mod common;
use common::{metric_iterations, s};

/// The test's time bound, package installation and cluster start included.
const DEADLINE: Duration = Duration::from_secs(290);
/// Env steps of the members that run to the end (CartPole: 256 per iteration, a PBT record every
/// 2048).
const STEPS: u64 = 24576;
const POPULATION: usize = 4;

/// `name` on PATH or in the usual system folders (CI's PATH may lack the sbin folders).
fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var("PATH").unwrap_or_default();
    path.split(':')
        .chain(["/usr/sbin", "/usr/bin", "/sbin", "/bin"])
        .map(|d| Path::new(d).join(name))
        .find(|p| p.is_file())
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|l| l.split_whitespace().next().map(|u| u == "0"))
        .unwrap_or(false)
}

const TOOLS: &[&str] = &[
    "munged",
    "slurmctld",
    "slurmd",
    "sbatch",
    "squeue",
    "scontrol",
    "scancel",
    "sinfo",
];

/// Installs Debian's `slurm-wlm` and `munge` if a tool is missing (as root, with apt-get).
fn install_if_missing() -> Result<(), String> {
    if TOOLS.iter().all(|t| which(t).is_some()) {
        return Ok(());
    }
    if !is_root() {
        return Err("slurm-wlm and munge are not installed, and installing them needs root".into());
    }
    let apt = which("apt-get").ok_or("slurm-wlm is not installed and there is no apt-get")?;
    eprintln!("installing slurm-wlm and munge with apt-get ...");
    let install = || {
        Command::new(&apt)
            .args([
                "install",
                "-y",
                "-qq",
                "--no-install-recommends",
                "slurm-wlm",
                "munge",
            ])
            .env("DEBIAN_FRONTEND", "noninteractive")
            .output()
    };
    let mut out = install().map_err(|e| format!("apt-get: {e}"))?;
    if !out.status.success() {
        let _ = Command::new(&apt).args(["update", "-qq"]).status();
        out = install().map_err(|e| format!("apt-get: {e}"))?;
    }
    if !out.status.success() {
        return Err(format!(
            "apt-get install slurm-wlm munge failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    match TOOLS.iter().find(|t| which(t).is_none()) {
        Some(t) => Err(format!("{t} is still missing after installing slurm-wlm")),
        None => Ok(()),
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A one-node Slurm cluster living in a temporary folder: its daemons are this test's children.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
    host: String,
    daemons: Vec<(&'static str, Child)>,
    stopped: bool,
}

impl Cluster {
    fn path(&self, p: &str) -> PathBuf {
        self.dir.path().join(p)
    }

    /// A Slurm client command for this cluster.
    fn cmd(&self, tool: &str) -> Command {
        let mut c = Command::new(which(tool).expect("installed"));
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn run(&self, tool: &str, args: &[&str]) -> Output {
        self.cmd(tool)
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("{tool}: {e}"))
    }

    fn spawn(&mut self, name: &'static str, program: &str, args: &[&str]) -> Result<(), String> {
        let log =
            std::fs::File::create(self.path(&format!("{name}.out"))).map_err(|e| e.to_string())?;
        let child = Command::new(which(program).ok_or(format!("no {program}"))?)
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .stdin(Stdio::null())
            .stdout(log.try_clone().map_err(|e| e.to_string())?)
            .stderr(log)
            .spawn()
            .map_err(|e| format!("{program}: {e}"))?;
        self.daemons.push((name, child));
        Ok(())
    }

    fn daemon_log(&self, name: &str) -> String {
        std::fs::read_to_string(self.path(&format!("{name}.out"))).unwrap_or_default()
    }

    /// Starts munged, slurmctld and slurmd; an error says why they could not start.
    fn start() -> Result<Self, String> {
        if !is_root() {
            return Err("not root: the Slurm and MUNGE daemons need root".into());
        }
        install_if_missing()?;
        let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
        // munged wants its socket's folder searchable by everyone.
        let mode = std::os::unix::fs::PermissionsExt::from_mode(0o755);
        std::fs::set_permissions(dir.path(), mode).map_err(|e| e.to_string())?;
        let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map_err(|e| e.to_string())?
            .trim()
            .split('.')
            .next()
            .unwrap_or_default()
            .to_string();
        let cpus = std::thread::available_parallelism().map_or(2, |n| n.get().max(2));
        let mem_mb = std::fs::read_to_string("/proc/meminfo")
            .unwrap_or_default()
            .lines()
            .find_map(|l| l.strip_prefix("MemTotal:"))
            .and_then(|l| l.split_whitespace().next()?.parse::<u64>().ok())
            .map_or(2048, |kb| kb / 1024 * 9 / 10);
        let d = dir.path();
        for sub in ["state", "spool", "logs"] {
            std::fs::create_dir_all(d.join(sub)).map_err(|e| e.to_string())?;
        }
        let key = d.join("munge.key");
        let mut bytes = vec![0u8; 1024];
        use std::io::Read as _;
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut bytes))
            .map_err(|e| e.to_string())?;
        std::fs::write(&key, &bytes).map_err(|e| e.to_string())?;
        std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o400))
            .map_err(|e| e.to_string())?;
        let socket = d.join("munge.socket");
        let (ctld_port, slurmd_port) = (free_port(), free_port());
        // A container-friendly one-node cluster: no cgroups (processes tracked through /proc), no
        // accounting database (jobcomp/filetxt records each job's end), requeued jobs eligible
        // again after 5 s (cred_expire, default 120 s).
        let conf_text = format!(
            "ClusterName=zootest
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={socket},cred_expire=5
StateSaveLocation={d}/state
SlurmdSpoolDir={d}/spool
SlurmctldPidFile={d}/slurmctld.pid
SlurmdPidFile={d}/slurmd.pid
SlurmctldLogFile={d}/slurmctld.log
SlurmdLogFile={d}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc={d}/jobcomp.txt
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
SlurmdParameters=config_overrides
KillWait=30
MinJobAge=600
SchedulerParameters=sched_interval=5,bf_interval=5
NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory={mem_mb} State=UNKNOWN
PartitionName=zoo Nodes={host} Default=YES MaxTime=INFINITE State=UP
",
            socket = socket.display(),
            d = d.display(),
        );
        let conf = d.join("slurm.conf");
        std::fs::write(&conf, conf_text).map_err(|e| e.to_string())?;
        let mut c = Cluster {
            dir,
            conf,
            host,
            daemons: Vec::new(),
            stopped: false,
        };
        let arg = |p: PathBuf| p.display().to_string();
        c.spawn(
            "munged",
            "munged",
            &[
                "--foreground",
                &format!("--key-file={}", arg(key)),
                &format!("--socket={}", arg(socket.clone())),
                &format!("--pid-file={}", arg(c.path("munged.pid"))),
                &format!("--log-file={}", arg(c.path("munged.log"))),
                &format!("--seed-file={}", arg(c.path("munged.seed"))),
            ],
        )?;
        let t0 = Instant::now();
        while !socket.exists() {
            if t0.elapsed() > Duration::from_secs(15) || c.exited().is_some() {
                return Err(format!("munged did not start: {}", c.daemon_log("munged")));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let conf_s = arg(c.conf.clone());
        c.spawn("slurmctld", "slurmctld", &["-D", "-i", "-f", &conf_s])?;
        c.spawn("slurmd", "slurmd", &["-D", "-f", &conf_s])?;
        let t0 = Instant::now();
        loop {
            if let Some(name) = c.exited() {
                return Err(format!("{name} exited: {}", c.daemon_log(name)));
            }
            let out = c.run("sinfo", &["-h", "-o", "%T"]);
            if String::from_utf8_lossy(&out.stdout).trim() == "idle" {
                return Ok(c);
            }
            if t0.elapsed() > Duration::from_secs(40) {
                return Err(format!(
                    "the node did not become idle: sinfo says {:?}; slurmctld: {}; slurmd: {}",
                    String::from_utf8_lossy(&out.stdout),
                    c.daemon_log("slurmctld"),
                    c.daemon_log("slurmd")
                ));
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// The first daemon that has exited, if any.
    fn exited(&mut self) -> Option<&'static str> {
        self.daemons
            .iter_mut()
            .find_map(|(n, c)| matches!(c.try_wait(), Ok(Some(_))).then_some(*n))
    }

    /// Pids of every process of this cluster: those whose environment names its slurm.conf
    /// (daemons, slurmctld's helper slurmscriptd, slurmstepd, job scripts, zoo members).
    fn processes(&self) -> Vec<u32> {
        let needle = format!("SLURM_CONF={}\0", self.conf.display());
        std::fs::read_dir("/proc")
            .map(|rd| {
                rd.filter_map(|e| e.ok()?.file_name().to_str()?.parse::<u32>().ok())
                    .filter(|pid| {
                        std::fs::read(format!("/proc/{pid}/environ"))
                            .is_ok_and(|env| contains(&env, needle.as_bytes()))
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    /// [`Self::processes`] less the daemons and slurmscriptd: what the jobs run.
    fn job_processes(&self) -> Vec<u32> {
        let daemons: BTreeSet<u32> = self.daemons.iter().map(|(_, c)| c.id()).collect();
        self.processes()
            .into_iter()
            .filter(|pid| !daemons.contains(pid))
            .filter(|pid| {
                !std::fs::read(format!("/proc/{pid}/cmdline"))
                    .is_ok_and(|c| contains(&c, b"slurmscriptd"))
            })
            .collect()
    }

    /// Cancels every job, waits for their processes to end, stops the daemons by pid (SIGTERM,
    /// then SIGKILL after 10 s), and returns what had to be killed by force.
    fn stop(&mut self) -> Vec<String> {
        self.stopped = true;
        let mut forced = Vec::new();
        if let Ok(out) = self.cmd("squeue").args(["-h", "-r", "-o", "%i"]).output() {
            let ids = String::from_utf8_lossy(&out.stdout).into_owned();
            let ids: Vec<&str> = ids.split_whitespace().collect();
            if !ids.is_empty() {
                let _ = self.cmd("scancel").args(&ids).output();
            }
        }
        let t0 = Instant::now();
        while !self.job_processes().is_empty() && t0.elapsed() < Duration::from_secs(45) {
            std::thread::sleep(Duration::from_millis(200));
        }
        for pid in self.job_processes() {
            forced.push(format!("job process {pid}"));
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
        }
        // slurmctld first (it would keep calling a stopped slurmd), munged last.
        self.daemons.sort_by_key(|(name, _)| match *name {
            "slurmctld" => 0,
            "slurmd" => 1,
            _ => 2,
        });
        for (name, child) in &mut self.daemons {
            let _ = Command::new("kill")
                .args(["-TERM", &child.id().to_string()])
                .status();
            let t0 = Instant::now();
            while child.try_wait().ok().flatten().is_none() {
                if t0.elapsed() > Duration::from_secs(10) {
                    forced.push(format!("{name} (pid {})", child.id()));
                    let _ = child.kill();
                    let _ = child.wait();
                    break;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        for pid in self.processes() {
            forced.push(format!("leftover process {pid}"));
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
        }
        forced
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if !self.stopped {
            let forced = self.stop();
            if !forced.is_empty() {
                eprintln!("killed by force: {forced:?}");
            }
        }
    }
}

fn contains(hay: &[u8], needle: &[u8]) -> bool {
    hay.windows(needle.len()).any(|w| w == needle)
}

/// The tests of this file start a cluster each: one at a time (the machine has 2 cores).
static ONE_CLUSTER: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn cluster_or_skip() -> Option<Cluster> {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    match Cluster::start() {
        Ok(c) => Some(c),
        Err(why) if !ci => {
            eprintln!("SKIPPED tests/slurm.rs: no Slurm cluster can be started here: {why}");
            None
        }
        Err(why) => panic!("CI=true, but the one-node Slurm cluster cannot start: {why}"),
    }
}

/// One array task as squeue shows it.
#[derive(Clone, Debug)]
struct Task {
    job: String,
    state: String,
}

/// The array's tasks by index (every state, finished ones included).
fn tasks(c: &Cluster, array: &str) -> BTreeMap<usize, Task> {
    let out = c.run(
        "squeue",
        &["-h", "-r", "-t", "all", "-j", array, "-o", "%K %A %T"],
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            let k = w.next()?.parse().ok()?;
            let job = w.next()?.to_string();
            let state = w.next()?.to_string();
            Some((k, Task { job, state }))
        })
        .collect()
}

fn member_log(c: &Cluster, array: &str, k: usize) -> String {
    std::fs::read_to_string(c.path(&format!("logs/zoo-pbt-{array}_{k}.out"))).unwrap_or_default()
}

fn records(ws: &Path, k: usize) -> Vec<Record> {
    let mut w = Vec::new();
    let r = all_records(ws, k, &mut w);
    assert!(w.is_empty(), "member {k}: {w:?}");
    r
}

/// Member `k`'s records are PBT iterations in increasing order, written in that order (1, 2, ...
/// without a gap unless a change emptied its episode window: a member waits for
/// `pbt.min_episodes` episodes after a replacement), and its metrics.csv has each training
/// iteration once, in order.
fn check_in_sequence(ws: &Path, k: usize) -> (Vec<Record>, Vec<u64>) {
    let recs = records(ws, k);
    let its: Vec<u64> = recs.iter().map(|r| r.iteration).collect();
    assert!(its.windows(2).all(|w| w[0] < w[1]), "member {k}: {its:?}");
    if read_history(ws, k).unwrap().is_empty() {
        assert_eq!(
            its,
            (1..=its.len() as u64).collect::<Vec<_>>(),
            "member {k}"
        );
    }
    assert!(
        recs.windows(2).all(|w| w[0].time_s <= w[1].time_s),
        "member {k}: records written out of order"
    );
    let rows = metric_iterations(&member_run_dir(ws, k));
    assert_eq!(
        rows,
        (1..=rows.len() as u64).collect::<Vec<_>>(),
        "member {k}: metrics.csv rows"
    );
    (recs, rows)
}

/// Lines of `log` that contain `pat`.
fn count(log: &str, pat: &str) -> usize {
    log.lines().filter(|l| l.contains(pat)).count()
}

/// The iteration of the first "stopped at the end of iteration N" line of `log` after `from`.
fn stop_iteration(log: &str) -> Option<u64> {
    log.split("stopped at the end of iteration ")
        .nth(1)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

#[test]
fn pbt_population_runs_as_a_slurm_job_array() {
    let _one = ONE_CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    let t0 = Instant::now();
    let Some(mut c) = cluster_or_skip() else {
        return;
    };
    let started = t0.elapsed();
    let ws = c.path("ws");
    let sbatch = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/pbt/slurm.sbatch");
    // The README's command: members 0-3, 2 at a time; member 3 crippled (lr 0) so that a PBT
    // replacement happens; member 1 with a budget it cannot finish before its time limit.
    let small = "--set train.eval_episodes=5 --set pbt.interval_steps=2048 \
        --set pbt.start_after_steps=2048 --set pbt.initial_delay_steps=4096 \
        --set pbt.min_episodes=5 --set pbt.objective_episodes=20 --set pbt.bottom_fraction=0.25 \
        --set pbt.mutate.epochs.max=32 --set pbt.mutate_at_start=false";
    let out = c
        .cmd("sbatch")
        .args([
            "--parsable",
            "--array=0-3%2",
            "--cpus-per-task=1",
            "--mem=500M",
            "--time=10",
            "--signal=B:USR1@50",
            &format!("--output={}/logs/zoo-pbt-%A_%a.out", c.dir.path().display()),
            sbatch,
        ])
        .env("ZOO", env!("CARGO_BIN_EXE_zoo"))
        .env("WORKSPACE", &ws)
        .env("ALGO", "ppo")
        .env("ENV", "cartpole")
        .env("POPULATION", POPULATION.to_string())
        .env("STEPS", STEPS.to_string())
        .env("SEED", "3")
        .env("THREADS", "1")
        .env("ZOO_ARGS", small)
        .env("ZOO_ARGS_1", "--set train.steps=100000000")
        .env(
            "ZOO_ARGS_3",
            "--set ppo.lr=0 --set ppo.lr_schedule=\"constant\"",
        )
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "sbatch: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let array = String::from_utf8_lossy(&out.stdout).trim().to_string();
    eprintln!(
        "cluster up in {:.1} s; array job {array}",
        started.as_secs_f64()
    );

    let record1 = |k: usize| ws.join(format!("{k}/records/000001.json")).exists();
    let mut max_running = 0;
    let mut jobs: BTreeMap<usize, BTreeSet<String>> = BTreeMap::new();
    let (mut requeued0, mut limited1, mut relaxed1, mut cancelled1) = (false, false, false, false);
    let mut records_before_cancel = 0;
    loop {
        assert!(
            t0.elapsed() < DEADLINE,
            "not done in {DEADLINE:?}: tasks {:?}\nmember logs:\n{}\nslurmctld log: {}",
            tasks(&c, &array),
            (0..POPULATION)
                .map(|k| member_log(&c, &array, k))
                .collect::<Vec<_>>()
                .join("\n----\n"),
            std::fs::read_to_string(c.path("slurmctld.log")).unwrap_or_default()
        );
        if let Some(name) = c.exited() {
            panic!("{name} exited: {}", c.daemon_log(name));
        }
        let t = tasks(&c, &array);
        let running = t.values().filter(|t| t.state == "RUNNING").count();
        max_running = max_running.max(running);
        for (k, task) in t.iter().filter(|(_, t)| t.state == "RUNNING") {
            jobs.entry(*k).or_default().insert(task.job.clone());
        }
        let is_running = |k: usize| t.get(&k).is_some_and(|t| t.state == "RUNNING");
        // Member 0: requeued from outside once it has a PBT record (and so a checkpoint).
        if !requeued0 && is_running(0) && record1(0) {
            let out = c.run("scontrol", &["requeue", &format!("{array}_0")]);
            assert!(out.status.success(), "{out:?}");
            eprintln!("{:.1} s: requeued member 0", t0.elapsed().as_secs_f64());
            requeued0 = true;
        }
        // Member 1: a 1-minute time limit; Slurm's warning (USR1, 50 s before) reaches the batch
        // script at its next time-limit check (every 30 s).
        if !limited1 && is_running(1) && record1(1) {
            let job = format!("JobId={array}_1");
            let out = c.run("scontrol", &["update", &job, "TimeLimit=1"]);
            assert!(out.status.success(), "{out:?}");
            eprintln!(
                "{:.1} s: member 1's time limit set to 1 minute",
                t0.elapsed().as_secs_f64()
            );
            limited1 = true;
        }
        let log1 = member_log(&c, &array, 1);
        if limited1 && !relaxed1 && log1.contains("time limit near: requeueing") {
            // Its requeued run gets its normal time limit back.
            let job = format!("JobId={array}_1");
            let out = c.run("scontrol", &["update", &job, "TimeLimit=10"]);
            assert!(out.status.success(), "{out:?}");
            eprintln!(
                "{:.1} s: member 1 requeued itself at its time-limit warning",
                t0.elapsed().as_secs_f64()
            );
            relaxed1 = true;
        }
        // Once its requeued run has written two more records, member 1 is cancelled (its budget
        // is out of reach on purpose).
        if relaxed1 && !cancelled1 && is_running(1) && count(&log1, "zoo-pbt: member 1 of") >= 2 {
            let done_before = stop_iteration(&log1).map_or(u64::MAX, |i| i * 256 / 2048);
            let n = records(&ws, 1).len() as u64;
            if n >= done_before + 2 {
                records_before_cancel = n;
                let out = c.run("scancel", &[&format!("{array}_1")]);
                assert!(out.status.success(), "{out:?}");
                eprintln!(
                    "{:.1} s: member 1 cancelled after {n} records",
                    t0.elapsed().as_secs_f64()
                );
                cancelled1 = true;
            }
        }
        let finished = t.len() == POPULATION
            && t.values()
                .all(|t| t.state == "COMPLETED" || t.state == "CANCELLED");
        if finished && cancelled1 {
            break;
        }
        if t.values()
            .any(|t| t.state == "FAILED" || t.state == "TIMEOUT")
        {
            panic!(
                "a task failed: {t:?}\n{}",
                (0..POPULATION)
                    .map(|k| member_log(&c, &array, k))
                    .collect::<Vec<_>>()
                    .join("\n")
            );
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    let ran_for = t0.elapsed();
    let logs: Vec<String> = (0..POPULATION).map(|k| member_log(&c, &array, k)).collect();
    let jobcomp = std::fs::read_to_string(c.path("jobcomp.txt")).unwrap();
    let forced = c.stop();
    let all_logs = logs.join("\n----\n");

    // Every member ran as a task of the one array, never more than 2 at a time.
    assert_eq!(max_running, 2, "{jobs:?}");
    for (k, log) in logs.iter().enumerate() {
        assert!(
            log.contains(&format!(
                "member {k} of {POPULATION}, array job {array} task {k}"
            )),
            "{all_logs}"
        );
        let final_state = if k == 1 { "CANCELLED" } else { "COMPLETED" };
        assert!(
            jobcomp
                .lines()
                .any(|l| l.contains(&format!("ArrayJobId={array} "))
                    && l.contains(&format!("ArrayTaskId={k} "))
                    && l.contains(&format!("JobState={final_state} "))
                    && l.contains(&format!("NodeList={} ", c.host))),
            "task {k}: {jobcomp}"
        );
    }
    assert_eq!(jobs.len(), POPULATION, "{jobs:?}");
    for (k, ids) in &jobs {
        assert_eq!(
            ids.len(),
            1,
            "task {k}: one job id across requeues: {ids:?}"
        );
    }

    // Members 0, 2, 3 finished their budget: each metrics row once, records in sequence.
    for k in [0, 2, 3] {
        let run = member_run_dir(&ws, k);
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["env_steps"], STEPS, "member {k}");
        let (recs, rows) = check_in_sequence(&ws, k);
        assert_eq!(recs.last().unwrap().iteration, STEPS / 2048, "member {k}");
        assert_eq!(rows.len() as u64, STEPS / 256, "member {k}");
    }

    // Member 0: the requeue's SIGTERM stopped it at an iteration boundary with a checkpoint (exit
    // 143, no requeue by the script); its second run resumed that checkpoint.
    let log0 = &logs[0];
    assert_eq!(count(log0, "zoo-pbt: member 0 of"), 2, "{log0}");
    assert!(log0.contains("SIGTERM received"), "{log0}");
    let stopped0 = stop_iteration(log0).unwrap_or_else(|| panic!("{log0}"));
    assert!(
        log0.contains(&format!("checkpoints/iter-{stopped0:08} written")),
        "{log0}"
    );
    assert!(stopped0 * 256 < STEPS, "{log0}");
    assert!(log0.contains("zoo exited with 143"), "{log0}");
    assert!(!log0.contains("requeueing"), "{log0}");
    let second0 = &log0[log0.find("restart 1").unwrap_or_else(|| panic!("{log0}"))..];
    assert!(
        second0.contains("holds a checkpoint: resuming it"),
        "{log0}"
    );
    assert!(second0.contains("resumed at PBT iteration"), "{log0}");
    assert!(second0.contains("zoo exited with 0"), "{log0}");

    // Member 1: stopped by the time-limit warning, requeued itself, resumed, then cancelled
    // (SIGTERM again: a checkpoint, exit 143, no requeue).
    let log1 = &logs[1];
    assert_eq!(count(log1, "zoo-pbt: member 1 of"), 2, "{log1}");
    assert_eq!(count(log1, "time limit near: requeueing"), 1, "{log1}");
    assert_eq!(count(log1, "zoo exited with 143"), 2, "{log1}");
    assert_eq!(count(log1, "stopped at the end of iteration"), 2, "{log1}");
    let second1 = &log1[log1.find("restart 1").unwrap_or_else(|| panic!("{log1}"))..];
    assert!(second1.contains("resumed at PBT iteration"), "{log1}");
    let stopped1 = stop_iteration(log1).unwrap();
    let (recs1, rows1) = check_in_sequence(&ws, 1);
    assert!(recs1.len() as u64 >= records_before_cancel, "{recs1:?}");
    assert!(
        rows1.len() as u64 > stopped1,
        "it trained on after the requeue"
    );
    assert!(!member_run_dir(&ws, 1).join("summary.json").exists());

    // PBT: the crippled member 3 took a leader's weights.
    let history = read_history(&ws, 3).unwrap();
    let replaced = history
        .iter()
        .find(|e| e.kind == "replaced")
        .unwrap_or_else(|| panic!("member 3 was never replaced: {history:?}\n{all_logs}"));
    assert!(replaced.source.is_some_and(|s| s < 3), "{replaced:?}");
    assert!(records(&ws, 3).last().unwrap().replacements >= 1);

    // The report works on the workspace.
    let out = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .args(["pbt", "--report", s(&ws)])
        .output()
        .unwrap();
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        table
            .lines()
            .filter(|l| l.starts_with(char::is_numeric))
            .count(),
        POPULATION,
        "{table}"
    );
    assert!(ws.join("report.csv").exists());

    // Everything stopped by itself: no job process and no daemon had to be killed.
    assert!(forced.is_empty(), "killed by force: {forced:?}");
    assert!(c.processes().is_empty(), "{:?}", c.processes());
    eprintln!(
        "array done in {:.1} s, whole test {:.1} s",
        (ran_for - started).as_secs_f64(),
        t0.elapsed().as_secs_f64()
    );
}

/// `zoo compare ARGS` with this cluster's `SLURM_CONF`: (exit code, stdout, stderr).
fn zoo_compare(c: &Cluster, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_zoo"))
        .env("SLURM_CONF", &c.conf)
        .arg("compare")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `OUT/slurm/jobs.json`: piece -> job id.
fn compare_jobs(out: &Path) -> BTreeMap<String, String> {
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("slurm/jobs.json")).unwrap()).unwrap();
    v["jobs"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_str().unwrap().to_string()))
        .collect()
}

/// Every job's state (`123_4` or `125` -> `RUNNING`), finished ones included.
fn job_states(c: &Cluster) -> BTreeMap<String, String> {
    let out = c.run("squeue", &["-h", "-r", "-t", "all", "-o", "%i %T"]);
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| {
            let (id, state) = l.split_once(' ')?;
            Some((id.to_string(), state.trim().to_string()))
        })
        .collect()
}

/// Every file under `dir`, relative, sorted.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                v.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    v.sort();
    v
}

/// The report's lines that hold numbers of the results (its tables), less those that depend on
/// the machine: wall times, rates, paths and command lines.
fn result_lines(md: &str) -> Vec<String> {
    md.lines()
        .filter(|l| l.starts_with('|'))
        .filter(|l| !l.contains(" s |") && !l.contains("/s") && !l.contains("zoo "))
        .map(str::to_string)
        .collect()
}

/// `zoo compare --slurm` on the smoke spec (deterministic, long enough to be interrupted): every
/// run is an array task, each evaluation waits for its run, the report for every evaluation.
/// Submitting again while the jobs wait submits nothing; one run is requeued (`scontrol requeue`)
/// and resumes its checkpoint in the same job; another is cancelled (`scancel`), which ends its
/// evaluation and the report too, and a third submission submits just those three again. The
/// report equals a local `zoo compare` of the same spec: the same evaluation CSVs byte for byte,
/// the same summary.csv and the same tables.
#[test]
fn compare_on_slurm_gives_the_local_report() {
    let _one = ONE_CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    let deadline = Duration::from_secs(240);
    let t0 = Instant::now();
    let Some(mut c) = cluster_or_skip() else {
        return;
    };
    let smoke = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/experiments/smoke.toml"
    ))
    .unwrap();
    // 80 iterations per run (a checkpoint each) instead of 2, in the deterministic mode.
    let text = smoke.replace("steps = 128", "steps = 5120").replace(
        "set = [\n",
        "set = [\n  \"train.deterministic=true\",\n  \"train.threads=1\",\n",
    );
    assert_ne!(text, smoke);
    let spec = c.path("smoke-det.toml");
    std::fs::write(&spec, text).unwrap();
    let (local, remote) = (c.path("local"), c.path("slurm"));

    // The same spec, locally.
    let (code, _, err) = zoo_compare(&c, &["--spec", s(&spec), "--out", s(&local), "--quiet"]);
    assert_eq!(code, 0, "{err}");
    eprintln!("local compare done at {:.1} s", t0.elapsed().as_secs_f64());

    let submit = |extra: &[&str]| {
        let mut args = vec![
            "--spec",
            s(&spec),
            "--out",
            s(&remote),
            "--slurm",
            "--sbatch-arg=--mem=500M",
            "--sbatch-arg=--time=10",
        ];
        args.extend_from_slice(extra);
        let (code, out, err) = zoo_compare(&c, &args);
        assert_eq!(code, 0, "{out}\n{err}");
        out
    };
    let first = submit(&[]);
    eprintln!("first submission:\n{first}");
    let jobs = compare_jobs(&remote);
    let keys: Vec<&str> = jobs.keys().map(String::as_str).collect();
    assert_eq!(
        keys,
        [
            "eval HA-fixed-0.7 seed 1",
            "eval SA seed 1",
            "report",
            "train HA-fixed-0.7 seed 1",
            "train SA seed 1"
        ],
        "{first}"
    );
    let (sa, ha) = (
        jobs["train SA seed 1"].clone(),
        jobs["train HA-fixed-0.7 seed 1"].clone(),
    );
    let array = sa.split('_').next().unwrap().to_string();
    assert_eq!(
        (sa.as_str(), ha.as_str()),
        (&*format!("{array}_0"), &*format!("{array}_1"))
    );
    assert!(
        first.contains(&format!(
            "eval SA seed 1: submitted as job {} after {sa}",
            jobs["eval SA seed 1"]
        )),
        "{first}"
    );

    // Submitting again while they wait or run submits nothing.
    let again = submit(&[]);
    assert_eq!(compare_jobs(&remote), jobs, "{again}");
    assert_eq!(again.matches(" kept (").count(), 5, "{again}");
    assert!(!again.contains("submitted as"), "{again}");

    // Requeue SA and cancel HA, each once it runs and has a checkpoint.
    let ckpt = |run: &str| {
        std::fs::read_dir(remote.join("runs").join(run).join("seed1/checkpoints"))
            .is_ok_and(|mut d| d.next().is_some())
    };
    let (mut requeued, mut cancelled) = (false, false);
    while !(requeued && cancelled) {
        assert!(t0.elapsed() < deadline, "{:?}", job_states(&c));
        let st = job_states(&c);
        let running = |id: &str| st.get(id).is_some_and(|s| s == "RUNNING");
        if !requeued && running(&sa) && ckpt("SA") {
            let out = c.run("scontrol", &["requeue", &sa]);
            assert!(out.status.success(), "{out:?}");
            requeued = true;
        }
        if !cancelled && running(&ha) && ckpt("HA-fixed-0.7") {
            let out = c.run("scancel", &[&ha]);
            assert!(out.status.success(), "{out:?}");
            cancelled = true;
        }
        assert!(
            requeued || st.get(&sa).is_none_or(|s| s != "COMPLETED"),
            "SA finished before it could be requeued: make the runs longer"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    // The cancelled training ends its evaluation and the report (their dependency can never be
    // satisfied); then a third submission submits those again and keeps SA's.
    let ended = |id: &str| {
        job_states(&c)
            .get(id)
            .is_some_and(|s| s == "CANCELLED" || s == "FAILED")
    };
    while !(ended(&ha) && ended(&jobs["eval HA-fixed-0.7 seed 1"]) && ended(&jobs["report"])) {
        assert!(t0.elapsed() < deadline, "{:?}", job_states(&c));
        std::thread::sleep(Duration::from_millis(200));
    }
    let third = submit(&[]);
    eprintln!("third submission:\n{third}");
    let jobs3 = compare_jobs(&remote);
    for key in [
        "train HA-fixed-0.7 seed 1",
        "eval HA-fixed-0.7 seed 1",
        "report",
    ] {
        assert_ne!(jobs3[key], jobs[key], "{key}: {third}");
        assert!(
            third.contains(&format!("{key}: submitted as job")),
            "{third}"
        );
    }
    assert!(
        jobs3["train HA-fixed-0.7 seed 1"].ends_with("_1"),
        "{third}"
    );
    let status = {
        let (code, out, err) =
            zoo_compare(&c, &["--spec", s(&spec), "--out", s(&remote), "--status"]);
        assert_eq!(code, 0, "{err}");
        out
    };
    eprintln!("{status}");
    assert!(status.contains("Slurm jobs:"), "{status}");
    assert!(
        status.contains(&format!(
            "train HA-fixed-0.7 seed 1: job {}",
            jobs3["train HA-fixed-0.7 seed 1"]
        )),
        "{status}"
    );

    // Wait for the report.
    loop {
        assert!(
            t0.elapsed() < deadline,
            "{:?}\n{:?}",
            job_states(&c),
            files_under(&remote.join("slurm/logs"))
        );
        match job_states(&c).get(&jobs3["report"]).map(String::as_str) {
            Some("COMPLETED") => break,
            Some("FAILED" | "CANCELLED" | "TIMEOUT") => panic!(
                "report job: {:?}\n{}",
                job_states(&c),
                files_under(&remote.join("slurm/logs"))
                    .iter()
                    .map(|f| std::fs::read_to_string(remote.join("slurm/logs").join(f)).unwrap())
                    .collect::<Vec<_>>()
                    .join("\n----\n")
            ),
            _ => std::thread::sleep(Duration::from_millis(250)),
        }
    }
    let log = |name: &str| {
        std::fs::read_to_string(remote.join("slurm/logs").join(name)).unwrap_or_default()
    };
    let sa_log = log(&format!("train-{array}_0.out"));
    eprintln!("SA's training log:\n{sa_log}");
    let pbt_out = pbt_arm_on_slurm(&c, &smoke, t0 + deadline);
    let forced = c.stop();
    assert!(forced.is_empty(), "killed by force: {forced:?}");

    // SA: one job, started twice (the requeue), stopped after a checkpoint, resumed.
    assert_eq!(count(&sa_log, "zoo-compare: job"), 2, "{sa_log}");
    assert!(sa_log.contains("zoo exited with 143"), "{sa_log}");
    assert!(sa_log.contains("SA seed 1: resuming"), "{sa_log}");
    let ha_array = jobs3["train HA-fixed-0.7 seed 1"]
        .split('_')
        .next()
        .unwrap()
        .to_string();
    let ha_log = log(&format!("train-{ha_array}_1.out"));
    assert!(ha_log.contains("HA-fixed-0.7 seed 1: resuming"), "{ha_log}");

    // The same numbers as the local comparison.
    let evals: Vec<PathBuf> = files_under(&local)
        .into_iter()
        .filter(|f| {
            f.extension().is_some_and(|e| e == "csv") && f.to_string_lossy().contains("eval/")
        })
        .collect();
    assert_eq!(evals.len(), 2 * 4, "{evals:?}");
    for f in &evals {
        assert_eq!(
            std::fs::read(local.join(f)).unwrap(),
            std::fs::read(remote.join(f)).unwrap_or_default(),
            "{}",
            f.display()
        );
    }
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(
        read(&local, "report/summary.csv"),
        read(&remote, "report/summary.csv")
    );
    let (lmd, rmd) = (
        read(&local, "report/report.md"),
        read(&remote, "report/report.md"),
    );
    assert!(result_lines(&lmd).len() > 10, "{lmd}");
    assert_eq!(result_lines(&lmd), result_lines(&rmd));
    eprintln!(
        "compare on Slurm: whole test {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    drop(pbt_out);
}

/// A PBT arm on Slurm: the smoke spec with a 2-member population instead of its second arm. The
/// members are the tasks of one array of their own, 2 at a time; the arm's evaluation waits for
/// both, and the report comes last. Returns the comparison's folder once its report is written.
fn pbt_arm_on_slurm(c: &Cluster, smoke: &str, deadline: Instant) -> PathBuf {
    let pbt_arm = r#"[[arm]]
name = "SA-PBT"
algo = "ppo"
env = "bimanual-catch-sa"
pbt = { population = 2, workers = 2 }
set = ["ppo.horizon=16", "ppo.minibatch_size=64", "ppo.hidden=[32, 32]", "pbt.interval_steps=64", "train.threads=1"]

[[arm]]
name = "HA-fixed-0.7""#;
    let text = smoke.replace("[[arm]]\nname = \"HA-fixed-0.7\"", pbt_arm);
    assert_ne!(text, smoke);
    let spec = c.path("pbt.toml");
    std::fs::write(&spec, text).unwrap();
    let out = c.path("pbt");
    let (code, submitted, err) = zoo_compare(
        c,
        &[
            "--spec",
            s(&spec),
            "--out",
            s(&out),
            "--slurm",
            "--sbatch-arg=--mem=500M",
        ],
    );
    assert_eq!(code, 0, "{submitted}\n{err}");
    eprintln!("PBT arm:\n{submitted}");
    let jobs = compare_jobs(&out);
    let (m0, m1) = (
        &jobs["train SA-PBT seed 1 member 0"],
        &jobs["train SA-PBT seed 1 member 1"],
    );
    let pbt_array = m0.split('_').next().unwrap();
    assert_eq!(m1.split('_').next().unwrap(), pbt_array, "{jobs:?}");
    assert_ne!(
        jobs["train SA seed 1"].split('_').next().unwrap(),
        pbt_array,
        "{jobs:?}"
    );
    assert!(
        submitted.contains(&format!(
            "eval SA-PBT seed 1: submitted as job {} after {m0}, {m1}",
            jobs["eval SA-PBT seed 1"]
        )),
        "{submitted}"
    );
    loop {
        assert!(Instant::now() < deadline, "{:?}", job_states(c));
        match job_states(c).get(&jobs["report"]).map(String::as_str) {
            Some("COMPLETED") => break,
            Some("FAILED" | "CANCELLED" | "TIMEOUT") => panic!(
                "{:?}\n{}",
                job_states(c),
                files_under(&out.join("slurm/logs"))
                    .iter()
                    .map(|f| std::fs::read_to_string(out.join("slurm/logs").join(f)).unwrap())
                    .collect::<Vec<_>>()
                    .join("\n----\n")
            ),
            _ => std::thread::sleep(Duration::from_millis(250)),
        }
    }
    for k in 0..2 {
        assert!(
            member_run_dir(&out.join("runs/SA-PBT/seed1"), k)
                .join("summary.json")
                .exists()
        );
    }
    let md = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(md.contains("| SA-PBT | 1 | 12 |"), "{md}");
    out
}

/// One training run over MPI as Slurm runs it (cargo feature `mpi`): `srun --mpi=pmix -n 2 zoo
/// train ...` on the one-node cluster; both ranks end with the same parameters and rank 0 wrote
/// the run.
#[cfg(feature = "mpi")]
#[test]
fn an_mpi_run_under_srun_with_pmix() {
    let _one = ONE_CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    let Some(mut c) = cluster_or_skip() else {
        return;
    };
    let run = c.path("ddppo");
    let out = c
        .cmd("srun")
        .args([
            "--mpi=pmix",
            "-n",
            "2",
            "--mem=1G",
            "--time=5",
            env!("CARGO_BIN_EXE_zoo"),
            "train",
            "--algo",
            "ppo",
            "--env",
            "cartpole",
            "--steps",
            "2048",
            "--set",
            "train.deterministic=true",
            "--quiet",
            "--out",
            s(&run),
        ])
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let forced = c.stop();
    eprintln!("srun --mpi=pmix -n 2 zoo train: {}\n{text}", out.status);
    assert!(out.status.success(), "{text}");
    let prints: Vec<&str> = text
        .lines()
        .filter_map(|l| l.split_once(": parameters fnv1a64 ").map(|p| p.1))
        .collect();
    assert_eq!(prints.len(), 2, "{text}");
    assert_eq!(prints[0], prints[1], "{text}");
    assert!(text.contains("rank 1 of 2"), "{text}");
    assert!(run.join("summary.json").exists());
    assert!(forced.is_empty(), "killed by force: {forced:?}");
}
