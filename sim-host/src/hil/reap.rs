//! Killing a robot program together with every process it started.
//!
//! A robot "program" may be a wrapper (a shell script starting `cisense-robot`, `ssh` to a
//! bench rig, a QEMU launcher) whose own children hold the link's pipes. Killing only the
//! direct child leaves them running, answering nothing and keeping the pipes open. The host
//! does not move its children into a process group of their own (Ctrl-C in a terminal must
//! still reach them), so the tree is found from the kernel's parent links instead: on Linux,
//! `/proc/<pid>/stat`'s fourth field. The whole tree is collected *before* any signal, because
//! a killed parent's children are re-parented at once and the chain is lost.
//!
//! Elsewhere (no `/proc`), only the direct child is killed, as before.
use std::process::Child;

/// SIGKILLs `child` and, on Linux, all its descendants; then reaps `child`.
pub(super) fn kill_tree(child: &mut Child) {
    #[cfg(target_os = "linux")]
    {
        let root = child.id();
        for pid in descendants(root) {
            // SAFETY: `kill` has no memory-safety preconditions; a pid that has exited since it
            // was listed makes it return ESRCH, which is ignored.
            unsafe {
                libc::kill(pid as libc::pid_t, libc::SIGKILL);
            }
        }
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// Every live descendant of `root` (not `root` itself), deepest last.
#[cfg(target_os = "linux")]
fn descendants(root: u32) -> Vec<u32> {
    let parents = process_parents();
    let mut tree = vec![root];
    let mut i = 0;
    while i < tree.len() {
        let p = tree[i];
        tree.extend(
            parents
                .iter()
                .filter(|&&(_, ppid)| ppid == p)
                .map(|&(pid, _)| pid),
        );
        i += 1;
    }
    tree.remove(0);
    tree
}

/// (pid, parent pid) of every process the host can see.
#[cfg(target_os = "linux")]
fn process_parents() -> Vec<(u32, u32)> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| {
        let pid: u32 = e.ok()?.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        Some((pid, parent_of(&stat)?))
    })
    .collect()
}

/// The parent pid in a `/proc/<pid>/stat` line: `pid (comm) state ppid …`, where `comm` may
/// itself contain spaces and parentheses, so the fields are counted after the *last* `)`.
#[cfg(target_os = "linux")]
fn parent_of(stat: &str) -> Option<u32> {
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(1)?.parse().ok()
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn parent_is_read_after_the_last_parenthesis() {
        assert_eq!(parent_of("42 (sh) S 7 42 42 0"), Some(7));
        assert_eq!(parent_of("43 (a) b (c)) R 9 1 1"), Some(9));
        assert_eq!(parent_of("garbage"), None);
    }

    #[test]
    fn a_grandchild_is_killed_with_its_parent() {
        let mut child = std::process::Command::new("sh")
            .arg("-c")
            .arg("sleep 300 & echo $!; wait")
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        std::io::BufRead::read_line(
            &mut std::io::BufReader::new(child.stdout.take().unwrap()),
            &mut line,
        )
        .unwrap();
        let grandchild: u32 = line.trim().parse().unwrap();
        assert!(descendants(child.id()).contains(&grandchild));
        kill_tree(&mut child);
        assert!(gone(grandchild), "grandchild {grandchild} still running");
    }

    /// Exited (no entry) or a zombie waiting for its new parent to reap it.
    fn gone(pid: u32) -> bool {
        for _ in 0..200 {
            match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
                Err(_) => return true,
                Ok(s) if s[s.rfind(')').unwrap() + 1..].trim_start().starts_with('Z') => {
                    return true
                }
                Ok(_) => std::thread::sleep(std::time::Duration::from_millis(5)),
            }
        }
        false
    }
}
