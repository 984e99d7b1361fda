//! PBT on a real Slurm: a one-node cluster (munged, slurmctld, slurmd from Debian's `munge` and
//! `slurm-wlm`, installed if missing) started in a temporary folder, the project's
//! `scripts/pbt/slurm.sbatch` submitted as a 4-member job array (2 at a time), one member requeued
//! with `scontrol requeue`, one stopped by Slurm's time-limit warning (it requeues itself), and
//! everything stopped by pid afterwards. See README, "Population-based training on a cluster".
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
use common::s;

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

/// The iteration numbers of a run's metrics.csv rows, in file order.
fn metric_iterations(run: &Path) -> Vec<u64> {
    std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap_or_default()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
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
