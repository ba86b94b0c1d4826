//! Shared helpers of the daemon's host tests: candump logs in the default layout, a daemon
//! process on a private iceoryx2 instance, and a subscriber in the test process.
#![allow(dead_code)]

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shieldpose_shm_types::{DaemonStats, FaceAttitude, ServiceNames};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A scratch directory removed at drop.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("shieldposed-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
    pub fn path(&self, f: &str) -> PathBuf {
        self.0.join(f)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A candump log being written: frames of the default layout.
#[derive(Default)]
pub struct Log {
    pub text: String,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02X}")).collect()
}

impl Log {
    pub fn raw(&mut self, t_s: f64, id: &str, data: &[u8]) {
        let _ = writeln!(self.text, "({t_s:.6}) can0 {id}#{}", hex(data));
    }
    pub fn line(&mut self, line: &str) {
        self.text.push_str(line);
        self.text.push('\n');
    }
    /// Column lengths (mm, rounded to the layout's micrometres) of support `n`.
    pub fn lengths(&mut self, t_s: f64, n: u8, fl: f64, fr: f64, rl: f64, rr: f64) {
        let um = |v: f64| ((v * 1000.0).round() as u32).to_le_bytes();
        let front: Vec<u8> = um(fl).iter().chain(um(fr).iter()).copied().collect();
        let rear: Vec<u8> = um(rl).iter().chain(um(rr).iter()).copied().collect();
        self.raw(t_s, &format!("{:03X}", 0x180 + u32::from(n)), &front);
        self.raw(t_s, &format!("{:03X}", 0x280 + u32::from(n)), &rear);
    }
    /// The four pressures (MPa) of support `n`.
    pub fn pressures(&mut self, t_s: f64, n: u8, p: [f64; 4]) {
        let data: Vec<u8> = p.iter().flat_map(|v| ((v * 100.0).round() as u16).to_le_bytes()).collect();
        self.raw(t_s, &format!("{:03X}", 0x380 + u32::from(n)), &data);
    }
    pub fn write(&self, path: &Path) {
        std::fs::write(path, &self.text).unwrap();
    }
}

/// The decoded value the daemon sees for a length written with [`Log::lengths`].
pub fn as_decoded(mm: f64) -> f64 {
    (mm * 1000.0).round() * 0.001
}

/// Writes a daemon config for a candump replay of `log` and returns its path.
pub fn config(dir: &Scratch, supports: &str, log: &Path, extra: &str) -> PathBuf {
    let text = format!(
        "[face]\nsupports = \"{supports}\"\n[source]\nkind = \"candump\"\npath = \"{}\"\npace = \"recorded\"\n{extra}\n",
        log.display()
    );
    let p = dir.path("shieldposed.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A unique iceoryx2 instance name for one test.
pub fn instance(test: &str) -> String {
    format!("t{}{}", std::process::id(), test)
}

pub fn spawn_daemon(cfg: &Path, instance: &str, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_shieldposed"))
        .arg("--config")
        .arg(cfg)
        .arg("--instance")
        .arg(instance)
        .arg("--log")
        .arg("warn")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn shieldposed")
}

/// A subscriber on a daemon instance's attitude and stats services (in this test process).
pub struct Sub {
    pub node: Node<ipc::Service>,
    pub attitude: Subscriber<ipc::Service, FaceAttitude, ()>,
    pub stats: Subscriber<ipc::Service, DaemonStats, ()>,
}

impl Sub {
    /// Waits (bounded) until the daemon created its services, then subscribes.
    pub fn connect(instance: &str, timeout: Duration) -> Sub {
        let names = ServiceNames::for_instance(Some(instance));
        let node =
            NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
        let start = Instant::now();
        loop {
            let att: ServiceName = names.attitude.as_str().try_into().unwrap();
            let st: ServiceName = names.stats.as_str().try_into().unwrap();
            let a = node.service_builder(&att).publish_subscribe::<FaceAttitude>().open();
            let s = node.service_builder(&st).publish_subscribe::<DaemonStats>().open();
            if let (Ok(a), Ok(s)) = (a, s) {
                let attitude = a.subscriber_builder().buffer_size(128).create().unwrap();
                let stats = s.subscriber_builder().buffer_size(16).create().unwrap();
                return Sub { node, attitude, stats };
            }
            assert!(start.elapsed() < timeout, "daemon services did not appear within {timeout:?}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Drains both subscriptions into the vectors.
    pub fn drain(&self, faces: &mut Vec<Box<FaceAttitude>>, stats: &mut Vec<DaemonStats>) {
        while let Ok(Some(s)) = self.attitude.receive() {
            faces.push(Box::new(*s));
        }
        while let Ok(Some(s)) = self.stats.receive() {
            stats.push(*s);
        }
    }

    /// Drains both subscriptions while `child` runs and once after it exited (bounded by
    /// `timeout`); its exit status. Samples are taken as they come: what a departed publisher
    /// left queued is not relied on.
    pub fn drain_until_exit(
        &self,
        child: &mut Child,
        timeout: Duration,
        faces: &mut Vec<Box<FaceAttitude>>,
        stats: &mut Vec<DaemonStats>,
    ) -> std::process::ExitStatus {
        let start = Instant::now();
        let status = loop {
            if let Some(st) = child.try_wait().unwrap() {
                break st;
            }
            self.drain(faces, stats);
            if start.elapsed() > timeout {
                let _ = child.kill();
                panic!("shieldposed did not exit within {timeout:?}");
            }
            std::thread::sleep(Duration::from_millis(2));
        };
        self.drain(faces, stats);
        status
    }
}

/// Waits for the child to exit (bounded); its exit status.
pub fn wait_exit(child: &mut Child, timeout: Duration) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            return st;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("shieldposed did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}
