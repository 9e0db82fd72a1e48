//! Joint states by name: every `sensor_msgs/msg/JointState` message of the topic is matched to
//! the wanted joint order by its names (any order, extra joints such as grippers ignored), and
//! its positions (and velocities) are stored in that order with its time stamp.

use super::cdr::JointState;
use super::StampSource;
use std::ops::Range;

/// Joint samples assembled from the messages of one topic.
#[derive(Debug, Clone, Default)]
pub struct JointSamples {
    /// The joint order.
    pub names: Vec<String>,
    /// Time stamps, ns, strictly increasing.
    pub stamps: Vec<i64>,
    /// Positions, `n × names.len()` row-major.
    pub values: Vec<f64>,
    /// Velocities from the messages, `n × names.len()`, when asked for.
    pub velocities: Option<Vec<f64>>,
    /// 1-based index of every sample's message on the topic.
    pub rows: Vec<usize>,
    /// Messages naming none of the joints (another publisher's, e.g. a gripper's), skipped.
    pub skipped: usize,
}

/// Turns messages into [`JointSamples`]; errors are one line without the file name.
#[derive(Debug)]
pub struct JointAssembler {
    wanted: Option<Vec<String>>,
    /// Whether the joint order was taken from the first message.
    from_first: bool,
    stamp: StampSource,
    max_messages: usize,
    /// The name lists seen most recently, each with the index in it of every wanted joint
    /// (`None`: it names none of them): publishers alternate between a few layouts, and a
    /// message of a known layout is matched without allocating.
    layouts: Vec<Layout>,
    /// The layout of the last message.
    last: usize,
    names_buf: Vec<Range<usize>>,
    messages: usize,
    out: JointSamples,
}

/// One name list of a message and where the wanted joints are in it.
#[derive(Debug)]
struct Layout {
    names: Vec<Vec<u8>>,
    perm: Option<Vec<usize>>,
}

impl Layout {
    fn matches(&self, js: &JointState<'_>) -> bool {
        self.names.len() == js.names.len() && self.names.iter().enumerate().all(|(i, n)| n.as_slice() == js.name(i))
    }
}

/// Most name lists remembered at once.
const LAYOUTS: usize = 16;

fn list(names: &[String]) -> String {
    let mut s: Vec<&str> = names.iter().take(12).map(String::as_str).collect();
    if names.len() > 12 {
        s.push("…");
    }
    s.join(", ")
}

impl JointAssembler {
    /// An assembler for the joints `wanted` in that order (`None`: the names of the first message,
    /// in its order), stamps from `stamp`, message velocities kept when `velocities`, at most
    /// `max_messages` messages.
    pub fn new(wanted: Option<Vec<String>>, stamp: StampSource, velocities: bool, max_messages: usize) -> Self {
        JointAssembler {
            out: JointSamples {
                names: wanted.clone().unwrap_or_default(),
                velocities: velocities.then(Vec::new),
                ..Default::default()
            },
            from_first: wanted.is_none(),
            wanted,
            stamp,
            max_messages,
            layouts: Vec::new(),
            last: 0,
            names_buf: Vec::new(),
            messages: 0,
        }
    }

    /// The index in `js` of every wanted joint, `None` when it names none of them.
    fn permutation(&mut self, js: &JointState<'_>) -> Result<Option<Vec<usize>>, String> {
        let n = js.names.len();
        let msg_names: Vec<&[u8]> = (0..n).map(|i| js.name(i)).collect();
        if self.wanted.is_none() {
            if n == 0 {
                return Ok(None);
            }
            let names: Vec<String> = msg_names.iter().map(|b| String::from_utf8_lossy(b).into_owned()).collect();
            self.out.names = names.clone();
            self.wanted = Some(names);
        }
        let wanted = self.wanted.as_ref().expect("set above");
        let mut perm = Vec::with_capacity(wanted.len());
        let mut missing = Vec::new();
        for w in wanted {
            let mut at = msg_names.iter().enumerate().filter(|(_, b)| **b == w.as_bytes()).map(|(i, _)| i);
            match (at.next(), at.next()) {
                (Some(i), None) => perm.push(i),
                (Some(_), Some(_)) => return Err(format!("names joint '{w}' twice")),
                (None, _) => missing.push(w.clone()),
            }
        }
        if perm.is_empty() {
            return Ok(None);
        }
        if !missing.is_empty() {
            let has: Vec<String> = msg_names.iter().map(|b| String::from_utf8_lossy(b).into_owned()).collect();
            let hint =
                if self.from_first { "; the order came from the first message: give it with --joints" } else { "" };
            return Err(format!(
                "names the joints {} but not {} (wanted: {}{hint})",
                list(&has),
                list(&missing),
                list(wanted)
            ));
        }
        Ok(Some(perm))
    }

    /// Adds one message received at `log_time` (ns); `Err` is the problem, without the message's
    /// position (the caller adds it).
    pub fn push(&mut self, log_time: u64, data: &[u8]) -> Result<(), String> {
        self.messages += 1;
        let js = JointState::decode(data, std::mem::take(&mut self.names_buf)).map_err(|e| e.0)?;
        if !self.layouts.get(self.last).is_some_and(|l| l.matches(&js)) {
            self.last = match self.layouts.iter().position(|l| l.matches(&js)) {
                Some(k) => k,
                None => {
                    let layout = Layout {
                        perm: self.permutation(&js)?,
                        names: (0..js.names.len()).map(|i| js.name(i).to_vec()).collect(),
                    };
                    if self.layouts.len() == LAYOUTS {
                        self.layouts.remove(0);
                    }
                    self.layouts.push(layout);
                    self.layouts.len() - 1
                }
            };
        }
        let Some(perm) = &self.layouts[self.last].perm else {
            self.out.skipped += 1;
            self.names_buf = js.names;
            return Ok(());
        };
        if self.out.stamps.len() >= self.max_messages {
            return Err(format!(
                "more than {} joint-state messages (raise the limit with NULLSPACE_MAX_MESSAGES)",
                self.max_messages
            ));
        }
        let stamp = match self.stamp {
            StampSource::Header => js.stamp,
            StampSource::Receive => {
                i64::try_from(log_time).map_err(|_| format!("receive time {log_time} ns is past the year 2262"))?
            }
        };
        if let Some(&last) = self.out.stamps.last() {
            if stamp <= last {
                let hint = match self.stamp {
                    StampSource::Header => " (--stamp receive takes the time the recorder received each message)",
                    StampSource::Receive => "",
                };
                return Err(format!(
                    "time stamp {stamp} ns is not after the previous message's {last} ns: stamps must strictly increase{hint}"
                ));
            }
        }
        for (j, &i) in perm.iter().enumerate() {
            let v = js.position.get(i);
            if !v.is_finite() {
                return Err(format!("joint '{}' has position {v}: positions must be finite", self.out.names[j]));
            }
        }
        if let Some(vel) = &mut self.out.velocities {
            if js.velocity.is_empty() {
                return Err("has no velocities (--velocity message needs the velocity field filled)".into());
            }
            for &i in perm {
                let v = js.velocity.get(i);
                if !v.is_finite() {
                    return Err(format!("a velocity of {v}: velocities must be finite"));
                }
                vel.push(v);
            }
        }
        self.out.values.extend(perm.iter().map(|&i| js.position.get(i)));
        self.out.stamps.push(stamp);
        self.out.rows.push(self.messages);
        self.names_buf = js.names;
        Ok(())
    }

    /// Messages seen so far (the 1-based index of the last one).
    pub fn messages(&self) -> usize {
        self.messages
    }

    /// The samples.
    pub fn finish(self) -> JointSamples {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::super::cdr::tests::joint_state;
    use super::*;

    #[test]
    fn joints_are_matched_by_name_in_any_order() {
        let wanted = Some(vec!["j1".to_string(), "j2".to_string()]);
        let mut a = JointAssembler::new(wanted, StampSource::Header, true, 100);
        a.push(0, &joint_state(true, 10, &["j1", "j2"], &[1.0, 2.0], &[0.1, 0.2])).unwrap();
        a.push(0, &joint_state(false, 20, &["gripper", "j2", "j1"], &[9.0, 4.0, 3.0], &[0.0, 0.4, 0.3])).unwrap();
        a.push(0, &joint_state(true, 25, &["gripper"], &[9.0], &[])).unwrap();
        a.push(0, &joint_state(true, 30, &["j2", "j1"], &[6.0, 5.0], &[0.6, 0.5])).unwrap();
        let s = a.finish();
        assert_eq!(s.values, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(s.velocities.unwrap(), vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
        assert_eq!((s.stamps, s.rows, s.skipped), (vec![10, 20, 30], vec![1, 2, 4], 1));
    }

    #[test]
    fn more_layouts_than_remembered_are_matched_again() {
        // 2 × (LAYOUTS + 4) messages cycling through LAYOUTS + 4 name lists (extra joints x0, x1, …)
        let wanted = Some(vec!["j1".to_string(), "j2".to_string()]);
        let mut a = JointAssembler::new(wanted, StampSource::Header, false, 1000);
        let k = LAYOUTS + 4;
        let extras: Vec<String> = (0..k).map(|e| format!("x{e}")).collect();
        for i in 0..2 * k {
            let e = extras[i % k].as_str();
            let (names, pos) = if i % 2 == 0 {
                ([e, "j2", "j1"], [0.0, -(i as f64), i as f64])
            } else {
                (["j1", e, "j2"], [i as f64, 0.0, -(i as f64)])
            };
            a.push(0, &joint_state(true, i as i64 + 1, &names, &pos, &[])).unwrap();
        }
        let s = a.finish();
        let want: Vec<f64> = (0..2 * k).flat_map(|i| [i as f64, -(i as f64)]).collect();
        assert_eq!(s.values, want);
    }

    #[test]
    fn default_order_is_the_first_message_and_receive_stamps() {
        let mut a = JointAssembler::new(None, StampSource::Receive, false, 100);
        a.push(7, &joint_state(true, 0, &["b", "a"], &[1.0, 2.0], &[])).unwrap();
        a.push(8, &joint_state(true, 0, &["a", "b"], &[3.0, 4.0], &[])).unwrap();
        let s = a.finish();
        assert_eq!((s.names, s.values, s.stamps), (vec!["b".into(), "a".into()], vec![1.0, 2.0, 4.0, 3.0], vec![7, 8]));
    }

    #[test]
    fn bad_messages_are_one_line_errors() {
        let wanted = || Some(vec!["j1".to_string(), "j2".to_string()]);
        let mut a = JointAssembler::new(wanted(), StampSource::Header, false, 100);
        let e = a.push(0, &joint_state(true, 1, &["j1", "x"], &[1.0, 2.0], &[])).unwrap_err();
        assert!(e.contains("but not j2"), "{e}");
        let mut a = JointAssembler::new(wanted(), StampSource::Header, false, 100);
        a.push(0, &joint_state(true, 5, &["j1", "j2"], &[1.0, 2.0], &[])).unwrap();
        let e = a.push(0, &joint_state(true, 5, &["j1", "j2"], &[1.0, 2.0], &[])).unwrap_err();
        assert!(e.contains("not after") && e.contains("--stamp receive"), "{e}");
        let e = a.push(0, &joint_state(true, 6, &["j1", "j2"], &[f64::NAN, 2.0], &[])).unwrap_err();
        assert!(e.contains("finite"), "{e}");
        let mut a = JointAssembler::new(wanted(), StampSource::Header, true, 100);
        let e = a.push(0, &joint_state(true, 1, &["j1", "j2"], &[1.0, 2.0], &[])).unwrap_err();
        assert!(e.contains("--velocity message"), "{e}");
        let mut a = JointAssembler::new(wanted(), StampSource::Header, false, 1);
        a.push(0, &joint_state(true, 1, &["j1", "j2"], &[1.0, 2.0], &[])).unwrap();
        let e = a.push(0, &joint_state(true, 2, &["j1", "j2"], &[1.0, 2.0], &[])).unwrap_err();
        assert!(e.contains("NULLSPACE_MAX_MESSAGES"), "{e}");
        let mut a = JointAssembler::new(wanted(), StampSource::Header, false, 10);
        let e = a.push(0, &joint_state(true, 1, &["j1", "j2", "j1"], &[1.0, 2.0, 3.0], &[])).unwrap_err();
        assert!(e.contains("twice"), "{e}");
    }
}
