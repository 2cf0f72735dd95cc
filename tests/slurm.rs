//! `ppm-drive slurm` on a real one-node Slurm cluster (Debian's slurmctld,
//! slurmd and munge, started by scripts/slurm-test-cluster.sh in a scratch
//! folder and stopped by PID when the test ends, even when it fails): a
//! 4-task array equals a local run of the same iterations; a cancelled
//! task is named by `slurm-status` and `merge`, and the printed command
//! re-renders it. The bad-input cases need no cluster.

mod common;

use ppm_drive::accum::Accumulator;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");
const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/slurm-test-cluster.sh");
const SCENE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/examples/cornell-caustic/scene.xml"
);
/// The render options of every run here: tiny, a fraction of a second.
const OPTIONS: [&str; 8] = ["-D", "res=32", "-m", "3000", "--spp", "1", "-n", "8"];
/// Generous: the machine may be loaded by other work.
const PATIENCE: Duration = Duration::from_secs(300);

/// One cluster at a time: they all use ports 6817 and 6818.
static CLUSTER: Mutex<()> = Mutex::new(());

/// A running test cluster; dropping it stops it (by PID) even when the
/// test panics.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    _one_at_a_time: std::sync::MutexGuard<'static, ()>,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let guard = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
        let dir = dir.join("cluster");
        let t = Instant::now();
        let out = Command::new("bash")
            .args([SCRIPT, "start"])
            .arg(&dir)
            .output()
            .unwrap();
        let cluster = Cluster {
            conf: dir.join("slurm.conf"),
            dir,
            _one_at_a_time: guard,
        };
        assert!(
            out.status.success(),
            "the test cluster did not start: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        eprintln!("test cluster up in {:.1} s", t.elapsed().as_secs_f64());
        cluster
    }

    /// The daemons' PIDs, as the script recorded them.
    fn pids(&self) -> Vec<i32> {
        ["munged", "slurmctld", "slurmd"]
            .iter()
            .map(|d| {
                let f = self.dir.join(format!("{d}.pid"));
                std::fs::read_to_string(&f).unwrap().trim().parse().unwrap()
            })
            .collect()
    }

    /// Stops the cluster and checks that no daemon and no job step is left.
    fn stop_and_check(self) {
        let (pids, spool) = (self.pids(), self.dir.join("spool"));
        drop(self);
        common::assert_gone(&pids);
        let steps: Vec<_> = std::fs::read_dir(&spool)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().starts_with("localhost_"))
            .collect();
        assert!(steps.is_empty(), "job steps left: {steps:?}");
    }

    /// A command with this cluster's SLURM_CONF.
    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    /// Runs `program args`, asserting success; returns stdout.
    fn run(&self, program: &str, args: &[&str]) -> String {
        let out = self.cmd(program).args(args).output().unwrap();
        assert!(out.status.success(), "{program} {args:?}: {}", text(&out));
        String::from_utf8_lossy(&out.stdout).to_string()
    }

    /// Waits until Slurm has none of `jobs` pending or running.
    fn wait(&self, jobs: &[&str]) {
        let t = Instant::now();
        loop {
            let q = self.run("squeue", &["-h", "-o", "%i %T %r", "-j", &jobs.join(",")]);
            if q.trim().is_empty() {
                eprintln!("jobs {jobs:?} done in {:.1} s", t.elapsed().as_secs_f64());
                return;
            }
            assert!(
                t.elapsed() < PATIENCE,
                "jobs {jobs:?} still queued after {PATIENCE:?} (is the machine very loaded?): {q}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Slurm's state of job `id` (kept for MinJobAge after it ends).
    fn state(&self, id: &str) -> String {
        let out = self.run("scontrol", &["show", "job", id]);
        out.split_whitespace()
            .find_map(|w| w.strip_prefix("JobState="))
            .unwrap_or("?")
            .to_string()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let out = Command::new("bash")
            .args([SCRIPT, "stop"])
            .arg(&self.dir)
            .output();
        if let Ok(o) = out
            && !o.status.success()
        {
            eprintln!(
                "stopping the test cluster: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
    }
}

fn text(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `--node-local` when the scratch folders are themselves under a
/// node-local path (a clone under /tmp, as CI's may be), which `slurm`
/// refuses otherwise; right for the one-node test cluster.
fn node_local() -> &'static [&'static str] {
    let t = env!("CARGO_TARGET_TMPDIR");
    let local = ["/tmp", "/var/tmp", "/dev/shm", "/run"]
        .iter()
        .any(|p| t == *p || t.starts_with(&format!("{p}/")));
    if local { &["--node-local"] } else { &[] }
}

/// A scratch folder under target/ (not /tmp: that is node-local).
fn scratch() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("slurm-")
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .unwrap()
}

/// The number after `word ` in `s`.
fn id_after(s: &str, word: &str) -> String {
    let rest = &s[s.find(word).unwrap_or_else(|| panic!("no '{word}' in {s}")) + word.len()..];
    rest.trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit())
        .collect()
}

/// The same iterations rendered on this machine, as an accumulator.
fn local_run(dir: &Path) -> Accumulator {
    let part = dir.join("local.ppmacc");
    let out = Command::new(BIN)
        .args(["render", SCENE])
        .args(OPTIONS)
        .arg("--partial")
        .arg(&part)
        .arg("-o")
        .arg(dir.join("local.exr"))
        .arg("-q")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    ppm_drive::run::load_accumulator(&part).unwrap().0
}

/// The largest relative difference of two accumulators' sums.
fn relative_difference(a: &Accumulator, b: &Accumulator) -> f64 {
    assert_eq!((a.width, a.height, a.count), (b.width, b.height, b.count));
    a.sums()
        .iter()
        .zip(b.sums())
        .map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(1e-300))
        .fold(0.0, f64::max)
}

/// The run's parts merged, checked against the local run: the sums to
/// 1e-12 relative, and the merged EXR against the local one.
fn check_against_local(scratch: &Path, run: &Path, image: &Path) {
    let parts: Vec<PathBuf> = (1..=4)
        .map(|k| run.join(format!("parts/task-{k}.ppmacc")))
        .collect();
    let merged = ppm_drive::merge::merge(&parts).unwrap();
    assert!(merged.missing.is_empty(), "{:?}", merged.missing);
    let local = local_run(scratch);
    let d = relative_difference(&merged.acc, &local);
    eprintln!("merged vs local: largest relative difference {d:e}");
    assert!(d <= 1e-12, "the merged sums differ from a local run by {d}");
    let a = ppm_drive::image::read_exr(image, None).unwrap();
    let b = ppm_drive::image::read_exr(&scratch.join("local.exr"), None).unwrap();
    let worst = a
        .data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| ((x - y).abs() / x.abs().max(y.abs()).max(1e-30)) as f64)
        .fold(0.0, f64::max);
    eprintln!("merged image vs local image: largest relative difference {worst:e}");
    assert!(worst <= 1e-6, "the merge job's image differs: {worst}");
}

/// `ppm-drive slurm ... --submit` with the standard options; returns
/// (array job, merge job).
fn submit(c: &Cluster, run: &Path, extra: &[&str]) -> (String, String) {
    let out = c
        .cmd(BIN)
        .args(["slurm", SCENE])
        .args(OPTIONS)
        .args(["--tasks", "4", "--dir"])
        .arg(run)
        .args(extra)
        .args(node_local())
        .arg("--submit")
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    eprint!("{stdout}");
    assert!(stdout.contains("scancel "), "{stdout}");
    (
        id_after(&stdout, "job array"),
        id_after(&stdout, "merge job"),
    )
}

fn a_four_task_array_equals_a_local_run() {
    let d = scratch();
    let c = Cluster::start(d.path());
    let run = d.path().join("run");
    let preview = run.join("preview.png");
    let t = Instant::now();
    let (array, merge) = submit(&c, &run, &["--preview", preview.to_str().unwrap()]);
    c.wait(&[&array, &merge]);
    eprintln!(
        "array and merge: {:.1} s from submission",
        t.elapsed().as_secs_f64()
    );
    assert_eq!(c.state(&merge), "COMPLETED");
    let status = c.run(BIN, &["slurm-status", run.to_str().unwrap()]);
    eprint!("{status}");
    assert!(
        status.contains("tasks: 4 done, 0 running, 0 pending, 0 failed"),
        "{status}"
    );
    assert!(
        status.contains("averaged so far: 8 of 8 iterations (1..8)"),
        "{status}"
    );
    assert!(preview.is_file());
    // The merge job's report: the whole run, every iteration averaged.
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["averaged_iterations"], 8, "{report}");
    assert_eq!(report["averaged"], "1..8", "{report}");
    assert_eq!(report["missing"], "", "{report}");
    assert_eq!(
        report["parts"].as_array().map(Vec::len),
        Some(4),
        "{report}"
    );
    assert_eq!(report["run"]["identity"]["photons"], 3000, "{report}");
    check_against_local(d.path(), &run, &run.join("ppm-drive.exr"));
    c.stop_and_check();
}

fn a_cancelled_task_is_named_and_rerun_alone() {
    let d = scratch();
    let c = Cluster::start(d.path());
    let run = d.path().join("run");
    // A drained node keeps the tasks pending, so that one can be cancelled.
    c.run(
        "scontrol",
        &["update", "nodename=localhost", "state=drain", "reason=test"],
    );
    let (array, merge) = submit(&c, &run, &[]);
    c.run("scancel", &[&format!("{array}_2")]);
    c.run(
        "scontrol",
        &["update", "nodename=localhost", "state=resume"],
    );
    c.wait(&[&array, &merge]);
    assert_eq!(
        c.state(&merge),
        "CANCELLED",
        "the merge waits for every task"
    );
    let status = c.run(BIN, &["slurm-status", run.to_str().unwrap()]);
    eprint!("{status}");
    assert!(status.contains("tasks: 3 done"), "{status}");
    assert!(
        status.contains("averaged so far: 6 of 8 iterations (1..2, 5..8)"),
        "{status}"
    );
    assert!(status.contains("task 2 (iterations 3..4)"), "{status}");

    let parts: Vec<String> = [1, 3, 4]
        .map(|k| {
            run.join(format!("parts/task-{k}.ppmacc"))
                .display()
                .to_string()
        })
        .to_vec();
    let out = c
        .cmd(BIN)
        .arg("merge")
        .args(&parts)
        .arg("-o")
        .arg(d.path().join("partial.exr"))
        .arg("--complete")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    eprint!("{err}");
    assert!(err.contains("iterations 3..4 are missing"), "{err}");
    let commands: Vec<&str> = err.split('`').skip(1).step_by(2).collect();
    let script = run.join("render.sbatch");
    assert_eq!(
        commands.first().copied(),
        Some(format!("sbatch --array=2 {}", script.display()).as_str()),
        "{err}"
    );
    // The printed commands, as printed: re-render task 2, then merge.
    for command in &commands[..2] {
        let job = id_after(&c.run("sh", &["-c", command]), "Submitted batch job");
        c.wait(&[&job]);
        assert_eq!(c.state(&job), "COMPLETED", "{command}");
    }
    let status = c.run(BIN, &["slurm-status", run.to_str().unwrap()]);
    assert!(
        status.contains("averaged so far: 8 of 8 iterations (1..8)"),
        "{status}"
    );
    check_against_local(d.path(), &run, &run.join("ppm-drive.exr"));
    c.stop_and_check();
}

/// `ppm-drive slurm` with `args` (after the scene) must fail with exit 2,
/// saying `want`, and submit nothing.
fn refused(c: Option<&Cluster>, scene: &str, args: &[&str], want: &str) {
    let mut cmd = match c {
        Some(c) => c.cmd(BIN),
        None => Command::new(BIN),
    };
    cmd.args(["slurm", scene]).args(args);
    if !want.contains("compute nodes will not see it") {
        cmd.args(node_local());
    }
    let out = cmd.output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(want), "{args:?}: wanted '{want}' in {err}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("submitted"));
}

fn bad_input_is_refused_before_anything_is_submitted() {
    let d = scratch();
    let dir = d.path().join("run");
    let dir = dir.to_str().unwrap();
    // The options given, then --tasks 4 and --dir DIR unless given.
    let base = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = OPTIONS.iter().map(|s| s.to_string()).collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        for (flag, value) in [("--tasks", "4"), ("--dir", dir)] {
            if !extra.contains(&flag) {
                v.extend([flag, value].map(String::from));
            }
        }
        v
    };
    let check = |scene: &str, extra: &[&str], want: &str| {
        let args = base(extra);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        refused(None, scene, &args, want);
    };
    check("no/such/scene.xml", &[], "does not exist");
    check(
        SCENE,
        &["--tasks", "9"],
        "--tasks 9 must be between 1 and --iterations 8",
    );
    check(
        SCENE,
        &["--dir", "/tmp/ppm-slurm-x"],
        "compute nodes will not see it",
    );
    check(
        SCENE,
        &["-o", "/dev/shm/x.exr"],
        "compute nodes will not see it",
    );
    check(
        SCENE,
        &["--range", "1..2"],
        "slurm gives each task its --range",
    );
    refused(
        None,
        SCENE,
        &["--time", "1m", "--tasks", "2", "--dir", dir],
        "give --iterations N",
    );
    // Parts of another run in DIR.
    let parts = d.path().join("run/parts");
    std::fs::create_dir_all(&parts).unwrap();
    let other = Command::new(BIN)
        .args([
            "render", SCENE, "-D", "res=32", "-m", "2000", "--spp", "1", "-n", "2",
        ])
        .args(["--range", "1..2", "--partial"])
        .arg(parts.join("task-1.ppmacc"))
        .arg("-q")
        .output()
        .unwrap();
    assert!(other.status.success(), "{}", text(&other));
    check(SCENE, &[], "parts of another run (photons differs");
}

fn sbatch_missing_and_a_bad_partition_are_refused() {
    let d = scratch();
    let dir = d.path().join("run");
    // No sbatch on PATH.
    let out = Command::new(BIN)
        .env("PATH", "/nonexistent")
        .args(["slurm", SCENE])
        .args(OPTIONS)
        .args(["--tasks", "2", "--submit", "--dir"])
        .arg(&dir)
        .args(node_local())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("apt-get install slurm-client"),
        "{}",
        text(&out)
    );
    let c = Cluster::start(d.path());
    let args = [
        "-D",
        "res=32",
        "-n",
        "8",
        "--tasks",
        "2",
        "--partition",
        "nosuch",
        "--submit",
        "--dir",
    ];
    let mut args: Vec<&str> = args.to_vec();
    args.push(dir.to_str().unwrap());
    refused(Some(&c), SCENE, &args, "Invalid partition name specified");
    let q = c.run("squeue", &["-h", "-t", "all"]);
    assert!(q.trim().is_empty() || !q.contains("ppm-"), "submitted: {q}");
}

fn main() -> std::process::ExitCode {
    let slurm = common::Need::slurm();
    let mut all = trials!(&slurm;
        a_four_task_array_equals_a_local_run,
        a_cancelled_task_is_named_and_rerun_alone,
        sbatch_missing_and_a_bad_partition_are_refused,
    );
    all.extend(
        trials!(&common::Need::nothing(); bad_input_is_refused_before_anything_is_submitted),
    );
    common::run(all)
}
