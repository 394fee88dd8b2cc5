//! `plan` on a real Slurm cluster, as docs/cluster.md runs it: a one-node cluster (munged,
//! slurmctld and slurmd from Debian's `munge` and `slurm-wlm`, a generated slurm.conf, all
//! on loopback and stopped after), a 4-task job array of `plan --shard`, merged, byte for
//! byte the unsharded run. `.ci/run` installs the packages; the test runs as root.

mod common;

use common::{contingency, ok, tmp};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};

/// The daemons, stopped when dropped.
struct Cluster {
    daemons: Vec<Child>,
    conf: PathBuf,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for d in self.daemons.iter_mut().rev() {
            let _ = d.kill();
            let _ = d.wait();
        }
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `name` from Debian's `sbin` (not on every user's PATH) where it is there, else from PATH.
fn program(name: &str) -> Command {
    let sbin = Path::new("/usr/sbin").join(name);
    Command::new(if sbin.exists() {
        sbin
    } else {
        PathBuf::from(name)
    })
}

fn daemon(name: &str, args: &[&str], log: &Path) -> Child {
    program(name)
        .args(args)
        .stdout(std::fs::File::create(log).unwrap())
        .stderr(std::fs::File::create(log.with_extension("err")).unwrap())
        .spawn()
        .unwrap_or_else(|e| panic!("{name}: {e} (install munge and slurm-wlm; .ci/run does)"))
}

/// munged, slurmctld and slurmd in `dir`, on free loopback ports.
fn start(dir: &Path) -> Cluster {
    use std::os::unix::fs::PermissionsExt;
    let p = |name: &str| dir.join(name).to_str().unwrap().to_owned();
    for sub in ["munge", "state", "spool"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        std::fs::set_permissions(dir.join(sub), std::fs::Permissions::from_mode(0o700)).unwrap();
    }
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700)).unwrap();
    let key = p("munge/munge.key");
    let made = program("mungekey").args(["-c", "-k", &key]).status();
    assert!(
        made.is_ok_and(|s| s.success()),
        "mungekey (install munge; .ci/run does)"
    );
    let mut daemons = vec![daemon(
        "munged",
        &[
            "-F",
            "--force",
            "--key-file",
            &key,
            "--socket",
            &p("munge/socket"),
            "--pid-file",
            &p("munge/pid"),
            "--log-file",
            &p("munge/log"),
            "--seed-file",
            &p("munge/seed"),
        ],
        &dir.join("munged.out"),
    )];
    let host =
        String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout).unwrap();
    let host = host.trim();
    let conf = dir.join("slurm.conf");
    std::fs::write(&conf, format!(
        "ClusterName=contingency-test\nSlurmctldHost={host}(127.0.0.1)\nSlurmctldPort={}\nSlurmdPort={}\n\
         AuthType=auth/munge\nAuthInfo=socket={}\nCredType=cred/munge\nSlurmUser=root\nSlurmdUser=root\n\
         StateSaveLocation={}\nSlurmdSpoolDir={}\nSlurmctldPidFile={}\nSlurmdPidFile={}\n\
         SlurmctldLogFile={}\nSlurmdLogFile={}\nProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
         SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nJobAcctGatherType=jobacct_gather/none\n\
         MpiDefault=none\nReturnToService=2\n\
         NodeName={host} NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN\n\
         PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
        free_port(), free_port(), p("munge/socket"), p("state"), p("spool"), p("slurmctld.pid"), p("slurmd.pid"),
        p("slurmctld.log"), p("slurmd.log"),
    )).unwrap();
    let conf_s = conf.to_str().unwrap().to_owned();
    common::wait_for("munged's socket", || dir.join("munge/socket").exists());
    daemons.push(daemon(
        "slurmctld",
        &["-D", "-f", &conf_s],
        &dir.join("slurmctld.out"),
    ));
    daemons.push(daemon(
        "slurmd",
        &["-D", "-f", &conf_s],
        &dir.join("slurmd.out"),
    ));
    let cluster = Cluster { daemons, conf };
    common::wait_for("the node idle", || {
        Command::new("sinfo")
            .args(["-h", "-o", "%t"])
            .env("SLURM_CONF", &cluster.conf)
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
    });
    cluster
}

#[test]
fn a_four_task_slurm_array_of_plan_shards_merges_into_the_unsharded_run() {
    let dir = tmp("slurm");
    let cluster = start(&dir.join("cluster"));
    let args = "--policies fixed-floor,q-eq3 --outcome mean_peak --n 6,10 --studies 24 --seed 3";
    let bin = env!("CARGO_BIN_EXE_contingency");
    let shards = dir.join("shards");
    // docs/cluster.md's job script, with this test's paths.
    let script = dir.join("plan.sbatch");
    std::fs::write(&script, format!(
        "#!/bin/sh\n#SBATCH --array=0-3\n#SBATCH --cpus-per-task=1\nexec {bin} plan {args} --threads 1 --shard \"$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT\" --out {}\n",
        shards.display()
    )).unwrap();
    let out = dir.join("slurm-%a.out");
    let status = Command::new("sbatch")
        .args([
            "--wait",
            "--output",
            out.to_str().unwrap(),
            script.to_str().unwrap(),
        ])
        .env("SLURM_CONF", &cluster.conf)
        .current_dir(&dir)
        .status()
        .expect("sbatch");
    assert!(
        status.success(),
        "the job array failed: {}",
        std::fs::read_to_string(dir.join("slurm-0.out")).unwrap_or_default()
    );
    let merged = dir.join("merged");
    common::merge(&shards, &merged);
    let whole = dir.join("whole");
    ok(&contingency()
        .arg("plan")
        .args(args.split(' '))
        .args(["--out", whole.to_str().unwrap()])
        .output()
        .unwrap());
    for f in ["plan.json", "plan-power.png", "plan-power.svg"] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f}"
        );
    }
    drop(cluster);
}
