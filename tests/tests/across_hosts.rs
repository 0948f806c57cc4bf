//! A component on another host: two network namespaces joined by a veth pair stand for the
//! two hosts. A2.1 with the solid attached from the other namespace over TLS gives the
//! all-local run's timeseries.csv byte for byte; a capture of the veth holds no plaintext;
//! a component with a wrong certificate or password is refused with a clear error, and the
//! run goes on undisturbed. Where namespaces cannot be made (no CAP_NET_ADMIN, no `ip`), the
//! test says so and skips.

mod common;
use common::*;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const END_TIME: &str = "case.end_time=10.0";

/// Run `ip ARGS`, Err(stderr) on failure.
fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("`ip` cannot run: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`ip {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// A namespace ("the other host") joined to this one by a veth pair.
struct OtherHost {
    ns: String,
    veth: String,
    here: String,
    there: String,
}

impl OtherHost {
    fn make() -> Result<OtherHost, String> {
        let id = std::process::id();
        let ns = format!("dam-xhost-{id}");
        let veth = format!("dx{}", id % 100_000);
        let peer = format!("dy{}", id % 100_000);
        let net = format!("10.234.{}", id % 250);
        let h = OtherHost {
            ns: ns.clone(),
            veth: veth.clone(),
            here: format!("{net}.1"),
            there: format!("{net}.2"),
        };
        ip(&["netns", "add", &ns])?;
        // From here on the drop cleans up whatever was made.
        let addr_here = format!("{}/24", h.here);
        let addr_there = format!("{}/24", h.there);
        ip(&["link", "add", &veth, "type", "veth", "peer", "name", &peer])?;
        ip(&["link", "set", &peer, "netns", &ns])?;
        ip(&["addr", "add", &addr_here, "dev", &veth])?;
        ip(&["link", "set", &veth, "up"])?;
        ip(&[
            "netns",
            "exec",
            &ns,
            "ip",
            "addr",
            "add",
            &addr_there,
            "dev",
            &peer,
        ])?;
        ip(&["netns", "exec", &ns, "ip", "link", "set", &peer, "up"])?;
        ip(&["netns", "exec", &ns, "ip", "link", "set", "lo", "up"])?;
        Ok(h)
    }

    /// A command run in the other namespace, with a /dev/shm of its own: another host
    /// shares no memory, so zenoh cannot move the fields through shared memory and they
    /// cross the veth.
    fn command(&self, program: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.ns, "unshare", "-m", "sh", "-c"])
            .arg("mount -t tmpfs tmpfs /dev/shm && exec \"$0\" \"$@\"")
            .arg(program);
        c
    }
}

impl Drop for OtherHost {
    fn drop(&mut self) {
        let _ = ip(&["link", "del", &self.veth]);
        let _ = ip(&["netns", "del", &self.ns]);
    }
}

struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A raw capture of every frame on `iface`, into `file`, until killed (Python's AF_PACKET).
fn capture(iface: &str, file: &Path) -> Killed {
    let script = format!(
        "import socket\n\
         s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(3))\n\
         s.bind(({iface:?}, 0))\n\
         f = open({:?}, 'wb', buffering=0)\n\
         while True:\n    f.write(s.recv(65536))\n",
        file.display().to_string()
    );
    let child = Command::new("python3")
        .args(["-c", &script])
        .stderr(Stdio::null())
        .spawn()
        .expect("python3 for the capture");
    Killed(child)
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The solid of the run `run` in the other namespace, connecting to `endpoint`.
fn remote_solid(
    host: &OtherHost,
    endpoint: &str,
    run: &str,
    certs: &Path,
    password: &str,
) -> Command {
    let mut c = host.command(&orchestrator_bin());
    c.args(["component", "solid", "--run", run, "--connect", endpoint])
        .arg("--tls-ca")
        .arg(certs.join("ca.pem"))
        .arg("--tls-certificate")
        .arg(certs.join("component.pem"))
        .arg("--tls-key")
        .arg(certs.join("component.key"))
        .env(schemas::auth::PASSWORD_ENV, password)
        .stdout(Stdio::null());
    c
}

/// A component that must be refused: it exits with an error within the connect timeout.
fn refused(c: &mut Command, what: &str) -> String {
    let start = Instant::now();
    let out = c.output().expect("the component starts");
    assert!(
        !out.status.success(),
        "{what}: joined the run\n{}",
        text(&out)
    );
    assert!(
        start.elapsed() < Duration::from_secs(40),
        "{what}: refused only after {:?}",
        start.elapsed()
    );
    text(&out)
}

#[test]
fn a_solid_on_another_host_joins_over_tls_and_nothing_else_does() {
    let host = match OtherHost::make() {
        Ok(h) => h,
        Err(why) => {
            println!("skipped: two network namespaces cannot be made here ({why}); the test needs CAP_NET_ADMIN and `ip`");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let case = workspace_root().join("cases/a2_1.toml");
    let case = case.display().to_string();

    // The all-local run.
    let local = root.join("local");
    let o = run_orchestrator(&[
        "run",
        &case,
        "--quiet",
        "--out",
        local.to_str().unwrap(),
        "--set",
        END_TIME,
    ]);
    assert!(o.status.success(), "{}", text(&o));

    // The certificates: the run's, and another CA's for the impostor.
    let certs = root.join("certs");
    let other = root.join("other-certs");
    for (d, h) in [(&certs, &host.here), (&other, &host.here)] {
        let o = run_orchestrator(&["certs", d.to_str().unwrap(), "--host", h]);
        assert!(o.status.success(), "{}", text(&o));
    }
    let c = |f: &str| certs.join(f).display().to_string();

    let password = schemas::auth::random_password();
    let port = free_port();
    let endpoint = format!("tls/{}:{port}", host.here);
    let across = root.join("across");
    let pcap = root.join("veth.raw");
    let _capture = capture(&host.veth, &pcap);
    std::thread::sleep(Duration::from_millis(500));
    let sets = [
        END_TIME.to_string(),
        format!("bus.listen=[{endpoint:?}]"),
        format!("bus.ca={:?}", c("ca.pem")),
        format!("bus.certificate={:?}", c("orchestrator.pem")),
        format!("bus.key={:?}", c("orchestrator.key")),
        "components.solid.attach=true".into(),
        "components.solid.run=\"xhost\"".into(),
        "coupling.start_timeout_s=120.0".into(),
    ];
    let mut run = Command::new(orchestrator_bin());
    run.args(["run", &case, "--quiet", "--out"])
        .arg(&across)
        .args(sets.iter().flat_map(|s| ["--set", s.as_str()]))
        .env(schemas::auth::PASSWORD_ENV, &password)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let orchestrator = run.spawn().unwrap();
    std::thread::sleep(Duration::from_secs(3));

    // A plaintext endpoint off loopback is refused before anything starts.
    let mut plain = remote_solid(
        &host,
        &format!("tcp/{}:{port}", host.here),
        "xhost",
        &certs,
        &password,
    );
    let e = refused(plain.stderr(Stdio::piped()), "plaintext");
    assert!(e.contains("not on loopback") && e.contains("tls/"), "{e}");
    // Another CA's certificate: refused by TLS.
    let e = refused(
        &mut remote_solid(&host, &endpoint, "xhost", &other, &password),
        "wrong certificate",
    );
    assert!(e.contains("cannot open the zenoh session"), "{e}");
    println!("wrong certificate: {}", e.lines().last().unwrap_or(""));
    // The right certificate with a wrong password: refused by the user/password check.
    let wrong = schemas::auth::random_password();
    let e = refused(
        &mut remote_solid(&host, &endpoint, "xhost", &certs, &wrong),
        "wrong password",
    );
    assert!(e.contains("cannot open the zenoh session"), "{e}");
    println!("wrong password: {}", e.lines().last().unwrap_or(""));

    // The solid itself.
    let solid = remote_solid(&host, &endpoint, "xhost", &certs, &password)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let _solid = Killed(solid);
    let out = orchestrator.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(
        std::fs::read(local.join("timeseries.csv")).unwrap(),
        std::fs::read(across.join("timeseries.csv")).unwrap(),
        "timeseries.csv across hosts and all local"
    );
    let s = summary(&across);
    assert_eq!(s["status"], "completed", "{s}");
    std::thread::sleep(Duration::from_millis(300));
    drop(_capture);
    let raw = std::fs::read(&pcap).unwrap_or_default();
    // The solid's traffic crossed the veth (100 coupling steps of the solid's node fields
    // and row values, over 5 kB each), in TLS records (application data, TLS 1.3 framing
    // 0x17 0x03 0x03).
    assert!(raw.len() > 500_000, "{} bytes captured", raw.len());
    let records = raw.windows(3).filter(|w| *w == [0x17, 0x03, 0x03]).count();
    assert!(
        records > 100,
        "{records} TLS application-data records captured"
    );
    for clear in [
        &b"do_step"[..],
        b"node_pressure",
        b"displacement",
        b"solid_nodes",
    ] {
        assert!(
            !raw.windows(clear.len()).any(|w| w == clear),
            "`{}` in the clear on the veth",
            String::from_utf8_lossy(clear)
        );
    }
    println!(
        "across hosts over TLS: {} bytes on the veth in {records} TLS records, no plaintext; timeseries.csv identical",
        raw.len()
    );
}
