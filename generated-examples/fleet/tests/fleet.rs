//! S7 with every robot in a process of its own over zenoh on loopback:
//! the closed loop matches the run in one process, and survives loss,
//! delay and a robot's restart. Every test starts its own simulator (which
//! starts and stops its robots), bounded in time.

use generated_examples::scenarios::s7::{run, S7Config, ROBOTS};
use std::collections::HashMap;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A run in a debug build takes seconds; this bounds a hung one.
const TIME_LIMIT: Duration = Duration::from_secs(300);

/// Runs `s7-fleet once` with `args` and returns its summary's fields.
fn once(args: &[&str]) -> HashMap<String, String> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_s7-fleet"))
        .arg("once")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start s7-fleet");
    let start = Instant::now();
    while child.try_wait().expect("poll s7-fleet").is_none() {
        if start.elapsed() > TIME_LIMIT {
            // The simulator's robots exit on their own once it is silent.
            let _ = child.kill();
            panic!("s7-fleet {args:?} ran past {TIME_LIMIT:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().expect("s7-fleet's output");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "s7-fleet {args:?} failed: {}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    let line = stdout.lines().find_map(|l| l.strip_prefix("summary ")).unwrap_or_else(|| panic!("no summary in {stdout}"));
    let (fields, arrivals) = line.split_once(" arrivals=").expect("arrivals last");
    let mut map: HashMap<String, String> =
        fields.split_whitespace().filter_map(|kv| kv.split_once('=')).map(|(k, v)| (k.to_string(), v.to_string())).collect();
    map.insert("arrivals".into(), arrivals.trim_matches('"').to_string());
    map
}

fn number(s: &HashMap<String, String>, key: &str) -> f64 {
    s.get(key).and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("{key} in {s:?}"))
}

#[test]
fn four_processes_give_the_loop_of_one_process() {
    let s = once(&["--cell", "0.5"]);
    assert_eq!(s["reached"], "true", "{s:?}");
    assert!(number(&s, "difference") <= 1e-12, "{s:?}");
    assert_eq!(number(&s, "stale"), 0.0);
    assert_eq!(number(&s, "missing"), 0.0);
    assert_eq!(number(&s, "processes"), 4.0);
    assert!(number(&s, "min_distance") >= 0.5);
    // Table 5.2 at c = 0.5: the steps and tuples of the run in one process
    // (its tuples in the loop, and the initial broadcast of N + 1 each).
    let config = S7Config::new(0.5);
    let one = run(&config).expect("S7 in one process");
    assert_eq!(number(&s, "steps"), one.iterations() as f64);
    assert_eq!(number(&s, "tuples"), (one.communication() + ROBOTS * (config.horizon + 1)) as f64);
    // Every message on the wire: a 28-byte header and 8 bytes a tuple,
    // one message per robot at the start and at each sample.
    let messages = 4.0 * (1.0 + number(&s, "steps"));
    assert_eq!(number(&s, "bytes"), 28.0 * messages + 8.0 * number(&s, "tuples"));
    // zenoh frames each message in a few bytes, not in hundreds.
    let framing = number(&s, "framing");
    assert!(framing > 0.0 && framing < 64.0, "{framing} bytes of framing a message");
}

#[test]
fn loss_and_delay_cost_no_collision_and_are_counted() {
    let s = once(&["--cell", "0.5", "--loss", "0.2", "--delay-probability", "0.3", "--delay", "1", "--seed", "2"]);
    assert!(number(&s, "min_distance") >= 0.5, "{s:?}");
    assert!(number(&s, "dropped") > 0.0 && number(&s, "delayed") > 0.0 && number(&s, "gaps") > 0.0, "{s:?}");
    assert!(number(&s, "stale") > 0.0, "stale predictions must be counted: {s:?}");
    // The faults are drawn at the senders, so the run over processes is
    // the run in one process with the same faults.
    assert!(number(&s, "difference") <= 1e-12, "{s:?}");
    assert_eq!(s["arrivals"], "all", "{s:?}");
}

#[test]
fn a_robot_killed_and_restarted_rejoins_and_the_run_completes() {
    let s = once(&["--cell", "0.5", "--restart", "3:20"]);
    assert_eq!(number(&s, "processes"), 5.0, "four robots and one restarted: {s:?}");
    assert_eq!(s["reached"], "true", "{s:?}");
    assert!(number(&s, "min_distance") >= 0.5, "{s:?}");
    assert!(number(&s, "difference") <= 1e-12, "{s:?}");
}
