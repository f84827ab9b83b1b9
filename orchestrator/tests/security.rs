//! Zenoh access control, user/password authentication and mutual TLS (README, "Security"), on
//! loopback. scripts/gen-certs.sh generates the certificates and renders the shipped templates
//! config/zenoh-secure-*.json5; each test moves the endpoint to a free port, starts controller-svc
//! with the controller's config, and connects clients that hold the right, the wrong or no
//! credentials. Each refusal is shown next to an accepted twin in the same setup, so that no test
//! can pass merely because nothing connects. Every process started here is stopped here by its PID.

mod common;

use common::{controller_binary, free_port, root, wait_exit, Proc};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};
use vsj_protocol::codec::{self, Encoding};
use vsj_protocol::{keys, PlantState, StepReply, StepRequest, StiffnessSample, VERSION};
use zenoh::Wait;

/// The endpoint written in the shipped templates; each test replaces its port.
const TEMPLATE_ADDRESS: &str = "127.0.0.1:7447";
/// How long a refused client waits for something it must never get.
const SILENCE: Duration = Duration::from_secs(2);
/// What forged payloads carry, so that a subscriber recognises them.
const FORGED: &str = "FORGED";

/// The certificates, passwords and rendered configs, generated afresh once per test binary run,
/// under cargo's temporary directory for integration tests (inside target/, so nothing is left in /tmp).
fn certs() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("security-certs");
        let _ = std::fs::remove_dir_all(&dir);
        let o = Command::new(root().join("scripts/gen-certs.sh"))
            .arg(&dir)
            .env("VSJ_TEST_CERTS", "1")
            .output()
            .expect("running scripts/gen-certs.sh (needs bash and openssl)");
        assert!(
            o.status.success(),
            "gen-certs.sh: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        dir
    })
}

fn fmu_exists() {
    assert!(
        root().join("target/fmu/vsj_space_manipulator.fmu").exists(),
        "run cargo xtask fmu first"
    );
}

/// A controller-svc listening on a free port with the shipped controller config (edited by `edit`).
struct Secure {
    dir: PathBuf,
    port: u16,
    controller: Proc,
    log: PathBuf,
}

impl Secure {
    fn start(name: &str, edit: impl FnOnce(String) -> String) -> Self {
        let dir = certs().join(name);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let port = free_port();
        let template = std::fs::read_to_string(certs().join("zenoh-secure-controller.json5"))
            .unwrap()
            .replace(TEMPLATE_ADDRESS, &format!("127.0.0.1:{port}"));
        let config = dir.join("controller.json5");
        std::fs::write(&config, edit(template)).unwrap();
        let log = dir.join("controller.log");
        let child = Command::new(controller_binary())
            .args(["--policy", "fixed", "--zenoh-config"])
            .arg(&config)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .unwrap();
        let secure = Self {
            dir,
            port,
            controller: Proc(child),
            log,
        };
        // The listener is up once its port accepts (the probe's TLS handshake fails harmlessly).
        let deadline = Instant::now() + Duration::from_secs(10);
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                Instant::now() < deadline,
                "controller-svc never listened: {}",
                secure.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        secure
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The rendered client config of `identity` (orchestrator or monitor), on this port.
    fn client_text(&self, identity: &str) -> String {
        std::fs::read_to_string(certs().join(format!("zenoh-secure-{identity}.json5")))
            .unwrap()
            .replace(TEMPLATE_ADDRESS, &format!("127.0.0.1:{}", self.port))
    }

    /// `identity`'s client config, with `changes` (key, JSON5 value) applied on top.
    fn client(&self, identity: &str, changes: &[(&str, String)]) -> zenoh::Config {
        let path = self.dir.join(format!("{identity}.json5"));
        std::fs::write(&path, self.client_text(identity)).unwrap();
        let mut config = zenoh::Config::from_file(&path).unwrap();
        for (key, value) in changes {
            config.insert_json5(key, value).unwrap();
        }
        config
    }

    /// Stops the controller with SIGTERM (by its PID) and returns what it logged.
    fn stop(mut self) -> String {
        let pid = self.controller.0.id().to_string();
        assert!(Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success());
        wait_exit(
            &mut self.controller,
            Duration::from_secs(5),
            "controller-svc ignores SIGTERM",
        );
        self.log()
    }
}

/// An attacker writes its own config: it keeps a client's credentials but drops the client-side
/// ACL, so that only the controller's ACL stands between it and the others.
fn attacker(mut changes: Vec<(&'static str, String)>) -> Vec<(&'static str, String)> {
    changes.push(("access_control/enabled", "false".into()));
    changes
}

fn json(value: impl serde::Serialize) -> String {
    serde_json::to_string(&value).unwrap()
}

fn open(config: zenoh::Config) -> zenoh::Session {
    zenoh::open(config).wait().expect("opening the session")
}

/// A valid first step of run `run`: any controller that receives it answers with a command.
fn first_step(run: &str) -> Vec<u8> {
    let request = StepRequest {
        version: VERSION,
        run: run.into(),
        seq: 0,
        t: 0.0,
        dt: 0.01,
        contact: false,
        state: PlantState::zeros(2),
    };
    codec::encode(&request, Encoding::Bincode).unwrap()
}

/// Sends `run`'s first step to every queryable that matches (not only the best one, Zenoh's
/// default), keeps every reply (by default Zenoh keeps one per key), and collects every reply until the query times out: the commands (Ok replies decoded)
/// and the number of error replies.
fn ask(session: &zenoh::Session, run: &str) -> (Vec<StepReply>, usize) {
    let replies = session
        .get(keys::step(run))
        .target(zenoh::query::QueryTarget::All)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .payload(first_step(run))
        .encoding(Encoding::Bincode.mime())
        .timeout(SILENCE)
        .wait()
        .unwrap();
    let (mut commands, mut errors) = (vec![], 0);
    while let Ok(reply) = replies.recv() {
        match reply.result() {
            Ok(sample) => commands.push(
                codec::decode::<StepReply>(&sample.payload().to_bytes(), Encoding::Bincode)
                    .unwrap(),
            ),
            Err(_) => errors += 1,
        }
    }
    (commands, errors)
}

/// Whether the controller's liveliness token for `run` shows up within `limit`.
fn sees_controller(session: &zenoh::Session, run: &str, limit: Duration) -> bool {
    let watch = session
        .liveliness()
        .declare_subscriber(keys::alive(run))
        .history(true)
        .wait()
        .unwrap();
    matches!(watch.recv_timeout(limit), Ok(Some(_)))
}

/// The zids of the sessions this one is connected to (a client: at most the controller).
fn connected_to(session: &zenoh::Session) -> usize {
    session.info().peers_zid().wait().count() + session.info().routers_zid().wait().count()
}

/// An accepted twin: opens, is connected to the controller, sees its token and gets a command.
fn assert_accepted(config: zenoh::Config, run: &str, what: &str) {
    let session = open(config);
    assert_eq!(connected_to(&session), 1, "{what}: not connected");
    assert!(
        sees_controller(&session, run, Duration::from_secs(5)),
        "{what}: no liveliness token"
    );
    let (commands, errors) = ask(&session, run);
    assert_eq!(
        (commands.len(), errors),
        (1, 0),
        "{what}: expected one command"
    );
    assert_eq!(commands[0].seq, 0);
}

/// A refused client: its session does not even open (a client's open fails when it cannot
/// establish its one connection within connect/timeout_ms).
fn assert_refused(config: zenoh::Config, what: &str) {
    let started = Instant::now();
    match zenoh::open(config).wait() {
        Err(e) => assert!(
            e.to_string().contains("Unable to connect"),
            "{what}: unexpected error {e}"
        ),
        Ok(session) => {
            let run = "refused";
            panic!(
                "{what}: the session opened (connected to {}, sees the controller: {}, commands: {:?})",
                connected_to(&session),
                sees_controller(&session, run, SILENCE),
                ask(&session, run).0.len()
            );
        }
    }
    assert!(started.elapsed() < Duration::from_secs(10));
}

/// `orchestrator run` of the paper's scenario (fixed policy, run `secure`) with the orchestrator
/// identity's config, against `secure`'s controller. Returns its output and its out directory.
fn secure_run(secure: &Secure) -> (std::process::Output, PathBuf) {
    let config = secure.dir.join("orchestrator.json5");
    std::fs::write(&config, secure.client_text("orchestrator")).unwrap();
    let out = secure.dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .args(["run", "scenarios/paper.toml", "--controller", "external"])
        .args(["--policy", "fixed", "--run", "secure", "--no-plots"])
        .arg("--zenoh-config")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    (o, out)
}

#[test]
fn an_orchestrator_with_its_certificate_and_password_completes_a_run() {
    fmu_exists();
    let secure = Secure::start("run", |t| t);
    let (o, out) = secure_run(&secure);
    assert!(
        o.status.success(),
        "{}\ncontroller: {}",
        String::from_utf8_lossy(&o.stderr),
        secure.log()
    );
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k_cmd = header.iter().position(|c| *c == "cmd.k_cmd[1]").unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 501);
    // 500 commands came back: the fixed policy's stiffness in every row but the last
    assert!(rows[..500]
        .iter()
        .all(|r| r[k_cmd].parse::<f64>() == Ok(3000.0)));
    // The orchestrator's run token passed the ACL: the controller freed the run when it went
    // away (within the 2 s end grace), not after the 60 s idle timeout.
    let deadline = Instant::now() + Duration::from_secs(20);
    while !secure
        .log()
        .contains("freed 1 run(s) whose orchestrator left")
    {
        assert!(
            std::time::Instant::now() < deadline,
            "the run was not freed when its orchestrator left: {}",
            secure.log()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let log = secure.stop();
    assert!(log.contains("(500 requests served, 0 refused,"), "{log}");
}

#[test]
fn an_unauthorised_query_gets_no_command_while_the_orchestrators_does() {
    let secure = Secure::start("query", |t| t);
    let password = |user: &str| {
        std::fs::read_to_string(certs().join("usrpwd.txt"))
            .unwrap()
            .lines()
            .find_map(|l| l.strip_prefix(&format!("{user}:")).map(str::to_string))
            .unwrap()
    };
    let orchestrator = open(secure.client("orchestrator", &[]));
    let monitor = open(secure.client("monitor", &attacker(vec![])));
    // A monitor's certificate with the orchestrator's user and password: both authentications
    // pass, but the ACL subjects ask for the pair (CN and user), so this matches none.
    let mixed = open(secure.client(
        "monitor",
        &attacker(vec![
            ("transport/auth/usrpwd/user", json("orchestrator")),
            (
                "transport/auth/usrpwd/password",
                json(password("orchestrator")),
            ),
        ]),
    ));
    for (session, who) in [
        (&orchestrator, "orchestrator"),
        (&monitor, "monitor"),
        (&mixed, "mixed"),
    ] {
        assert_eq!(connected_to(session), 1, "{who} is not connected");
    }
    assert!(sees_controller(
        &orchestrator,
        "probe",
        Duration::from_secs(5)
    ));
    // The monitor may watch the controller's liveliness too; the mixed identity may not.
    assert!(sees_controller(&monitor, "probe", Duration::from_secs(5)));
    assert!(!sees_controller(&mixed, "probe", SILENCE));
    // A monitor sees the stiffness the controller publishes for each step it serves.
    let observer = open(secure.client("monitor", &[]));
    let samples = observer
        .declare_subscriber("vsj/**")
        .with(zenoh::handlers::RingChannel::new(10_000))
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));

    // The three queries at the same time, each for its own run.
    let asks: Vec<_> = [
        (orchestrator, "probe-orchestrator"),
        (monitor, "probe-monitor"),
        (mixed, "probe-mixed"),
    ]
    .into_iter()
    .map(|(session, run)| std::thread::spawn(move || ask(&session, run)))
    .collect();
    let answers: Vec<_> = asks.into_iter().map(|a| a.join().unwrap()).collect();
    assert_eq!(answers[0].0.len(), 1, "the orchestrator gets its command");
    assert_eq!(answers[0].1, 0);
    assert_eq!(answers[1], (vec![], 0), "the monitor gets nothing");
    assert_eq!(answers[2], (vec![], 0), "the mixed identity gets nothing");

    // The controller ran only the orchestrator's step: its run alone published.
    let mut runs = std::collections::BTreeSet::new();
    while let Ok(Some(sample)) = samples.try_recv() {
        runs.insert(
            keys::run_of(sample.key_expr().as_str())
                .unwrap()
                .to_string(),
        );
    }
    assert_eq!(
        runs.into_iter().collect::<Vec<_>>(),
        ["probe-orchestrator"],
        "runs that published"
    );
    let log = secure.stop();
    assert!(log.contains("(1 requests served, 0 refused,"), "{log}");
}

#[test]
fn forged_samples_and_a_hijacking_queryable_reach_no_one() {
    fmu_exists();
    // A hole in the ACL for this test only: monitors may publish and serve queries under
    // vsj/acl-test-hole/. Forgeries there must arrive, which shows that the path from the forger
    // to the others exists, and that the ACL alone stops the forgeries everywhere else.
    let hole_run = "acl-test-hole";
    let secure = Secure::start("forged", |t| {
        let anchor = "{\n        id: \"subscribe\"";
        let policy =
            "rules: [\"see-liveliness\", \"watch-liveliness\", \"subscribe\", \"receive-samples\"]";
        assert!(
            t.contains(anchor) && t.contains(policy),
            "the controller template changed: update this test"
        );
        let rule = format!(
            "{{ id: \"test-hole\", messages: [\"put\", \"declare_queryable\", \"query\", \"reply\"], \
             flows: [\"ingress\", \"egress\"], permission: \"allow\", key_exprs: [\"vsj/{hole_run}/**\"] }},\n      {anchor}"
        );
        let opened = policy.replace(
            "\"receive-samples\"]",
            "\"receive-samples\", \"test-hole\"]",
        );
        t.replacen(anchor, &rule, 1).replace(policy, &opened)
    });
    let observer = open(secure.client("monitor", &[]));
    let samples = observer
        .declare_subscriber("vsj/**")
        .with(zenoh::handlers::RingChannel::new(20_000))
        .wait()
        .unwrap();

    // The forger holds a monitor's certificate and password: it may subscribe, nothing more.
    let forger = open(secure.client("monitor", &attacker(vec![])));
    let forged_command = StepReply {
        version: VERSION,
        seq: 4242,
        tau_d: vec![0.0; 2],
        brake: vec![false; 2],
        tau_r: vec![0.0; 2],
        k_cmd: vec![600.0; 2],
        k_desired: vec![600.0; 2],
        theta_r_desired: vec![0.0; 2],
        stats: None,
    };
    let forged_command = codec::encode(&forged_command, Encoding::Bincode).unwrap();
    let _hijackers: Vec<_> = ["secure", hole_run]
        .into_iter()
        .map(|run| {
            let reply = forged_command.clone();
            forger
                .declare_queryable(keys::step(run))
                .callback(move |query| {
                    let _ = query
                        .reply(query.key_expr().clone(), reply.clone())
                        .encoding(Encoding::Bincode.mime())
                        .wait();
                })
                .wait()
                .unwrap()
        })
        .collect();
    let forged_sample = StiffnessSample {
        version: VERSION,
        run: FORGED.into(),
        seq: 999_999,
        t: -1.0,
        k_actual: vec![600.0; 2],
        k_desired: vec![600.0; 2],
    };
    let forged_sample = codec::encode(&forged_sample, Encoding::Bincode).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let publishing = {
        let stop = stop.clone();
        let forger = forger.clone();
        std::thread::spawn(move || {
            let mut sent = 0;
            while !stop.load(Ordering::Relaxed) {
                for run in ["secure", hole_run] {
                    for key in [
                        keys::stiffness(run),
                        keys::telemetry(run),
                        keys::optimizer(run),
                    ] {
                        forger
                            .put(key, forged_sample.clone())
                            .encoding(Encoding::Bincode.mime())
                            .wait()
                            .unwrap();
                        sent += 1;
                    }
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            sent
        })
    };
    std::thread::sleep(Duration::from_millis(300));

    // A whole run while the forger publishes and serves.
    let (o, out) = secure_run(&secure);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let k_cmd = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "cmd.k_cmd[1]")
        .unwrap();
    assert!(
        csv.lines()
            .skip(1)
            .take(500)
            .all(|r| r.split(',').nth(k_cmd) == Some("3000")),
        "every command came from the controller's fixed policy"
    );

    // The orchestrator's queries: through the hole, the hijacker answers too; elsewhere only the controller.
    let orchestrator = open(secure.client("orchestrator", &[]));
    let mut through_hole: Vec<u64> = ask(&orchestrator, hole_run)
        .0
        .iter()
        .map(|c| c.seq)
        .collect();
    through_hole.sort();
    assert_eq!(
        through_hole,
        [0, 4242],
        "the controller's and the hole's hijacker's commands"
    );
    let elsewhere: Vec<u64> = ask(&orchestrator, "secure")
        .0
        .iter()
        .map(|c| c.seq)
        .collect();
    assert_eq!(elsewhere, [0], "the controller's command alone");

    stop.store(true, Ordering::Relaxed);
    let sent = publishing.join().unwrap();
    assert!(sent > 100, "the forger published {sent} samples");
    std::thread::sleep(Duration::from_millis(300));
    let (mut real, mut forged, mut forged_through_hole) = (std::collections::BTreeSet::new(), 0, 0);
    while let Ok(Some(sample)) = samples.try_recv() {
        let key = sample.key_expr().as_str().to_string();
        let payload = sample.payload().to_bytes();
        let marked = payload
            .windows(FORGED.len())
            .any(|w| w == FORGED.as_bytes());
        match (keys::run_of(&key), marked) {
            (Some(run), true) if run == hole_run => forged_through_hole += 1,
            (_, true) => forged += 1,
            (Some("secure"), false) if key == keys::stiffness("secure") => {
                let s: StiffnessSample = codec::decode(&payload, Encoding::Bincode).unwrap();
                assert!(s.run == "secure" && (0.0..5.0).contains(&s.t), "{s:?}");
                real.insert(s.seq);
            }
            _ => {}
        }
    }
    assert_eq!(
        forged, 0,
        "forged samples outside the hole reached the subscriber"
    );
    assert!(
        forged_through_hole > 0,
        "nothing came through the hole: the test proves nothing"
    );
    // every step of the run (the query that reset the run last added a seq 0)
    assert_eq!(
        real,
        (0..500).collect(),
        "the subscriber's stiffness samples from the controller"
    );
    secure.stop();
}

/// Shorter than the templates' 3 s, for clients expected to fail.
fn quick(mut changes: Vec<(&'static str, String)>) -> Vec<(&'static str, String)> {
    changes.push(("connect/timeout_ms", "1500".into()));
    changes
}

#[test]
fn a_wrong_password_or_user_cannot_connect() {
    let secure = Secure::start("password", |t| t);
    assert_refused(
        secure.client(
            "orchestrator",
            &quick(vec![("transport/auth/usrpwd/password", json("wrong"))]),
        ),
        "a wrong password",
    );
    assert_refused(
        secure.client(
            "orchestrator",
            &quick(vec![("transport/auth/usrpwd/user", json("intruder"))]),
        ),
        "an unknown user",
    );
    assert_refused(
        secure.client(
            "orchestrator",
            &quick(vec![
                ("transport/auth/usrpwd/user", "null".into()),
                ("transport/auth/usrpwd/password", "null".into()),
            ]),
        ),
        "no user and password",
    );
    // What a user sees from the command line.
    let config = secure.dir.join("wrong-password.json5");
    let text = secure.client_text("orchestrator");
    let password = text
        .lines()
        .find_map(|l| {
            l.trim()
                .strip_prefix("usrpwd: { user: \"orchestrator\", password: \"")
        })
        .and_then(|rest| rest.split('"').next())
        .expect("the password line of the orchestrator template")
        .to_string();
    std::fs::write(&config, text.replace(&password, "wrong")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .args([
            "run",
            "scenarios/paper.toml",
            "--controller",
            "external",
            "--no-plots",
            "--out",
        ])
        .arg(secure.dir.join("out"))
        .arg("--zenoh-config")
        .arg(&config)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("opening the Zenoh session") && err.contains("Unable to connect"),
        "{err}"
    );
    assert_accepted(
        secure.client("orchestrator", &[]),
        "password",
        "the right password",
    );
    let log = secure.stop();
    assert!(log.contains("(1 requests served"), "{log}");
}

#[test]
fn a_certificate_from_another_ca_cannot_connect() {
    let secure = Secure::start("other-ca", |t| t);
    let other = |file: &str| json(certs().join(file));
    assert_refused(
        secure.client(
            "orchestrator",
            &quick(vec![
                (
                    "transport/link/tls/connect_certificate",
                    other("other-orchestrator.pem"),
                ),
                (
                    "transport/link/tls/connect_private_key",
                    other("other-orchestrator-key.pem"),
                ),
            ]),
        ),
        "CN=orchestrator from another CA",
    );
    assert_accepted(
        secure.client("orchestrator", &[]),
        "other-ca",
        "CN=orchestrator from our CA",
    );
    secure.stop();
}

#[test]
fn a_client_without_a_certificate_cannot_connect() {
    let secure = Secure::start("no-cert", |t| t);
    assert_refused(
        secure.client(
            "orchestrator",
            &quick(vec![
                ("transport/link/tls/enable_mtls", "false".into()),
                ("transport/link/tls/connect_certificate", "null".into()),
                ("transport/link/tls/connect_private_key", "null".into()),
            ]),
        ),
        "no client certificate",
    );
    assert_accepted(
        secure.client("orchestrator", &[]),
        "no-cert",
        "with its certificate",
    );
    secure.stop();
}

#[test]
fn a_client_takes_nothing_from_a_listener_that_is_not_the_controller() {
    // The rogue listener's certificate is valid for 127.0.0.1 but has CN=rogue-server, like a
    // publicly issued certificate for the controller's host, which Zenoh's TLS client would accept.
    let rogue = Secure::start("rogue", |t| {
        let cert = certs().join("controller").display().to_string();
        let rogue = certs().join("rogue-server").display().to_string();
        assert!(t.contains(&cert));
        t.replace(&cert, &rogue)
    });
    let session = open(rogue.client("orchestrator", &[]));
    assert_eq!(
        connected_to(&session),
        1,
        "TLS and the password let it connect"
    );
    assert!(!sees_controller(&session, "rogue", SILENCE));
    assert_eq!(ask(&session, "rogue"), (vec![], 0));
    drop(session);
    let log = rogue.stop();
    assert!(log.contains("(0 requests served"), "{log}");
    // The twin: the same client config, against the controller.
    let secure = Secure::start("not-rogue", |t| t);
    assert_accepted(
        secure.client("orchestrator", &[]),
        "not-rogue",
        "the controller",
    );
    secure.stop();
}

#[test]
fn a_missing_certificate_file_is_named_at_start() {
    let dir = certs().join("missing");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let stderr = |o: &std::process::Output| String::from_utf8_lossy(&o.stderr).into_owned();

    // The listener's certificate, in controller-svc.
    let missing = dir.join("no-such-controller.pem").display().to_string();
    let text = std::fs::read_to_string(certs().join("zenoh-secure-controller.json5")).unwrap();
    let cert = certs().join("controller.pem").display().to_string();
    assert!(text.contains(&cert));
    let config = dir.join("controller.json5");
    std::fs::write(&config, text.replace(&cert, &missing)).unwrap();
    let o = Command::new(controller_binary())
        .arg("--zenoh-config")
        .arg(&config)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("transport/link/tls/listen_certificate") && err.contains(&missing),
        "{err}"
    );

    // A client's certificate, in the orchestrator: without the check, Zenoh reports only
    // "Unable to connect ... Timeout!" after connect/timeout_ms.
    let missing = dir.join("no-such-orchestrator.pem").display().to_string();
    let text = std::fs::read_to_string(certs().join("zenoh-secure-orchestrator.json5")).unwrap();
    let cert = certs().join("orchestrator.pem").display().to_string();
    assert!(text.contains(&cert));
    let config = dir.join("orchestrator.json5");
    std::fs::write(&config, text.replace(&cert, &missing)).unwrap();
    let started = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_orchestrator"))
        .current_dir(root())
        .args([
            "run",
            "scenarios/paper.toml",
            "--controller",
            "external",
            "--no-plots",
            "--out",
        ])
        .arg(dir.join("out"))
        .arg("--zenoh-config")
        .arg(&config)
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("transport/link/tls/connect_certificate") && err.contains(&missing),
        "{err}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(2),
        "the check waited for a connection"
    );
}

/// vsj-dashboard, built next to the orchestrator binary.
fn dashboard_binary() -> PathBuf {
    let path = PathBuf::from(env!("CARGO_BIN_EXE_orchestrator")).with_file_name("vsj-dashboard");
    assert!(
        path.exists(),
        "{} missing: cargo build --release -p vsj-dashboard",
        path.display()
    );
    path
}

/// GET `path` from the dashboard at `address`; the parsed JSON body, or Null (404 and errors).
fn dashboard_get(address: &str, path: &str) -> serde_json::Value {
    use std::io::{Read, Write};
    let Ok(mut stream) = std::net::TcpStream::connect(address) else {
        return serde_json::Value::Null;
    };
    let _ = write!(
        stream,
        "GET {path} HTTP/1.1\r\nHost: {address}\r\nConnection: close\r\n\r\n"
    );
    let mut response = String::new();
    let _ = stream.read_to_string(&mut response);
    match response.split_once("\r\n\r\n") {
        Some((head, body)) if head.contains(" 200 ") => {
            serde_json::from_str(body).unwrap_or_default()
        }
        _ => serde_json::Value::Null,
    }
}

#[test]
fn the_dashboard_identity_may_subscribe_and_nothing_else() {
    use std::io::BufRead;
    fmu_exists();
    let secure = Secure::start("dashboard", |t| t);
    // The dashboard itself, with its own identity's config (certificate CN dashboard, user dashboard).
    let config = secure.dir.join("dashboard.json5");
    std::fs::write(&config, secure.client_text("dashboard")).unwrap();
    let mut child = Command::new(dashboard_binary())
        .args(["--http", "127.0.0.1:0", "--zenoh-config"])
        .arg(&config)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let _dashboard = Proc(child);
    let mut line = String::new();
    std::io::BufReader::new(stdout)
        .read_line(&mut line)
        .unwrap();
    let address = line
        .trim()
        .strip_prefix("vsj-dashboard: serving http://")
        .unwrap_or_else(|| panic!("not the ready line: {line:?}"))
        .trim_end_matches('/')
        .to_string();
    let deadline = Instant::now() + Duration::from_secs(10);
    while dashboard_get(&address, "/api/status")["zenoh"]["connected"] != true {
        assert!(
            Instant::now() < deadline,
            "the dashboard did not connect: {}",
            secure.log()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));

    // The accepted twin: a whole secure run reaches the dashboard, the orchestrator's case
    // announcements included (their one allowed put).
    let (o, _) = secure_run(&secure);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let run = dashboard_get(&address, "/api/runs/secure");
        let case = &run["cases"][0];
        if case["samples"] == 500 && case["phase"] == "finished" {
            assert_eq!(case["label"], "fixed");
            assert_eq!(case["last_seq"], 499);
            assert!(case["metrics"]["base_rate_p2p"].is_number(), "{case}");
            break;
        }
        assert!(
            Instant::now() < deadline,
            "the dashboard did not get the run: {}",
            dashboard_get(&address, "/api/status")["runs"]
        );
        std::thread::sleep(Duration::from_millis(50));
    }

    // Refused: everything but subscribing, with the dashboard's credentials and no client-side ACL.
    let intruder = open(secure.client("dashboard", &attacker(vec![])));
    assert_eq!(
        connected_to(&intruder),
        1,
        "the dashboard identity connects"
    );
    let observer = open(secure.client("monitor", &[]));
    let samples = observer
        .declare_subscriber("vsj/**")
        .with(zenoh::handlers::RingChannel::new(1000))
        .wait()
        .unwrap();
    let forged_token_key = keys::alive("forged-by-dashboard");
    let tokens = observer
        .liveliness()
        .declare_subscriber(&forged_token_key)
        .history(true)
        .with(zenoh::handlers::RingChannel::new(100))
        .wait()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    // a query: no command (the orchestrator's twin gets one)
    assert_eq!(
        ask(&intruder, "forged-by-dashboard"),
        (vec![], 0),
        "the dashboard identity may not query"
    );
    let orchestrator = open(secure.client("orchestrator", &[]));
    assert_eq!(
        ask(&orchestrator, "dashboard-twin").0.len(),
        1,
        "the orchestrator may"
    );
    // puts, a case announcement and a stiffness sample, a queryable and a token
    let sample = StiffnessSample {
        version: VERSION,
        run: "forged-by-dashboard".into(),
        seq: 0,
        t: 0.0,
        k_actual: vec![600.0; 2],
        k_desired: vec![600.0; 2],
    };
    intruder
        .put(
            keys::stiffness("forged-by-dashboard"),
            codec::encode(&sample, Encoding::Bincode).unwrap(),
        )
        .encoding(Encoding::Bincode.mime())
        .wait()
        .unwrap();
    intruder
        .put(keys::case("forged-by-dashboard"), FORGED)
        .encoding(Encoding::Json.mime())
        .wait()
        .unwrap();
    let hijack = codec::encode(
        &StepReply {
            version: VERSION,
            seq: 4242,
            tau_d: vec![0.0; 2],
            brake: vec![false; 2],
            tau_r: vec![0.0; 2],
            k_cmd: vec![600.0; 2],
            k_desired: vec![600.0; 2],
            theta_r_desired: vec![0.0; 2],
            stats: None,
        },
        Encoding::Bincode,
    )
    .unwrap();
    let _queryable = intruder
        .declare_queryable(keys::step("dashboard-hijack"))
        .callback(move |query| {
            let _ = query
                .reply(query.key_expr().clone(), hijack.clone())
                .encoding(Encoding::Bincode.mime())
                .wait();
        })
        .wait()
        .unwrap();
    let _token = intruder
        .liveliness()
        .declare_token(&forged_token_key)
        .wait()
        .unwrap();
    std::thread::sleep(SILENCE);
    let mut forged = vec![];
    while let Ok(Some(s)) = samples.try_recv() {
        if keys::run_of(s.key_expr().as_str()) == Some("forged-by-dashboard") {
            forged.push(s.key_expr().to_string());
        }
    }
    assert!(forged.is_empty(), "forged puts arrived: {forged:?}");
    while let Ok(Some(t)) = tokens.try_recv() {
        assert_ne!(
            t.key_expr().as_str(),
            forged_token_key,
            "a forged token arrived"
        );
    }
    assert!(
        dashboard_get(&address, "/api/runs/forged-by-dashboard").is_null(),
        "the dashboard saw the forgeries"
    );
    let seqs: Vec<u64> = ask(&orchestrator, "dashboard-hijack")
        .0
        .iter()
        .map(|c| c.seq)
        .collect();
    assert_eq!(
        seqs,
        [0],
        "the controller's command alone: the dashboard identity's queryable serves no one"
    );
    secure.stop();
}
