//! A fake NAO that speaks qi messaging: the ServiceDirectory a libqi client asks for on
//! connect, and an ALMotion with NAOqi's names and signatures that keeps joint angles,
//! simulates motion time (a blocking call replies when the motion would end), rejects
//! out-of-limit or malformed commands with an Error reply, and logs every command.
//!
//! [`Robot`] answers calls (no I/O); [`serve`] runs it on a TCP listener and [`serve_stream`]
//! on any byte stream (a pty), one thread per connection and one per call, so a blocking
//! motion does not hold other calls up.

use contingency_drivers::qi::connection::read_messages;
use contingency_protocol::qi::{Flags, HeaderRepr, Limits, MessageType, Type, Value};
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// NAO V5 leg joint limits (rad; naoqi.md) and speeds (rad/s).
pub const LEG_LIMITS: [(&str, f32, f32, f32); 12] = [
    ("LHipYawPitch", -1.145303, 0.740810, 4.16174),
    ("LHipRoll", -0.379472, 0.790477, 4.16174),
    ("LHipPitch", -1.535889, 0.484090, 6.40239),
    ("LKneePitch", -0.092346, 2.112528, 6.40239),
    ("LAnklePitch", -1.189516, 0.922747, 6.40239),
    ("LAnkleRoll", -0.397880, 0.769001, 4.16174),
    ("RHipYawPitch", -1.145303, 0.740810, 4.16174),
    ("RHipRoll", -0.790477, 0.379472, 4.16174),
    ("RHipPitch", -1.535889, 0.484090, 6.40239),
    ("RKneePitch", -0.103083, 2.120198, 6.40239),
    ("RAnklePitch", -1.186448, 0.932056, 6.40239),
    ("RAnkleRoll", -0.768992, 0.397935, 4.16174),
];

/// The chains `setStiffnesses` and friends accept besides joint names.
const CHAINS: [(&str, &str); 3] = [("LLeg", "L"), ("RLeg", "R"), ("Body", "")];

/// One logged command.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// Seconds since the robot started.
    pub at_s: f64,
    /// Method and its arguments, as text.
    pub call: String,
    /// Whether it was carried out (false: answered with an Error).
    pub accepted: bool,
    /// The Error's text when refused.
    pub error: Option<String>,
}

/// A joint's state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Joint {
    min: f32,
    max: f32,
    speed: f32,
    angle: f32,
    stiffness: f32,
}

/// The simulated robot: joints, wakefulness, the command log.
#[derive(Debug)]
pub struct Robot {
    joints: BTreeMap<String, Joint>,
    awake: bool,
    started: Instant,
    /// Factor on simulated motion time (2 = twice as fast as a real robot).
    speed: f64,
    log: Vec<Command>,
    /// Motion calls after which the robot stalls: it takes commands and never answers.
    stall_after: Option<u64>,
    motion_calls: u64,
    endpoint: String,
    watcher: Option<MotionWatcher>,
}

/// Called when the robot starts moving its joints on command (the simulated infant sees the
/// reward kick).
pub struct MotionWatcher(Box<dyn FnMut() + Send>);

impl MotionWatcher {
    /// Calls `f` at the start of every joint motion.
    pub fn new(f: impl FnMut() + Send + 'static) -> MotionWatcher {
        MotionWatcher(Box::new(f))
    }
}

impl std::fmt::Debug for MotionWatcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("MotionWatcher")
    }
}

/// The ALMotion calls that move joints.
const JOINT_MOTIONS: [&str; 3] = [
    "angleInterpolation",
    "angleInterpolationWithSpeed",
    "setAngles",
];

/// What the robot answers to one call.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// A Reply with this payload, after this delay (the motion's duration).
    Reply(Vec<u8>, Duration),
    /// An Error holding this message.
    Error(String),
    /// No answer ever (a stalled robot).
    Silence,
}

/// Method uids of the fake ALMotion, and their signatures (name, parameters, return).
const MOTION_METHODS: [(u32, &str, &str, &str); 10] = [
    (100, "wakeUp", "()", "v"),
    (101, "rest", "()", "v"),
    (102, "robotIsWakeUp", "()", "b"),
    (103, "setStiffnesses", "(mm)", "v"),
    (104, "stiffnessInterpolation", "(mmm)", "v"),
    (105, "angleInterpolation", "(mmmb)", "v"),
    (106, "angleInterpolationWithSpeed", "(mmf)", "v"),
    (107, "setAngles", "(mmf)", "v"),
    (108, "getAngles", "(mb)", "[f]"),
    (109, "getLimits", "(s)", "m"),
];

/// Methods every qi object has.
const OBJECT_METHODS: [(u32, &str, &str, &str); 8] = [
    (0, "registerEvent", "(IIL)", "L"),
    (1, "unregisterEvent", "(IIL)", "v"),
    (2, "metaObject", "(I)", META_OBJECT),
    (3, "terminate", "(I)", "v"),
    (5, "property", "(m)", "m"),
    (6, "setProperty", "(mm)", "v"),
    (7, "properties", "()", "[s]"),
    (8, "registerEventWithSignature", "(IILs)", "L"),
];

/// ServiceDirectory's own methods.
const DIRECTORY_METHODS: [(u32, &str, &str, &str); 3] = [
    (100, "service", "(s)", SERVICE_INFO),
    (101, "services", "()", "[(sIsI[s]ss)]"),
    (108, "machineId", "()", "s"),
];

const META_OBJECT: &str = "({I(Issss[(ss)]s)}{I(Iss)}{I(Iss)}s)";
const SERVICE_INFO: &str = "(sIsI[s]ss)";
const MACHINE_ID: &str = "hw-sim-fake-nao";
const MOTION_ID: u32 = 2;

fn ty(signature: &str) -> Type {
    // Signatures of this module's tables, checked by its tests.
    Type::parse(signature).unwrap_or(Type::Void)
}

fn meta_object(methods: &[(u32, &str, &str, &str)], signals: &[(u32, &str, &str)]) -> Value {
    let method = |&(uid, name, params, returns): &(u32, &str, &str, &str)| {
        (
            Value::UInt32(uid),
            Value::Tuple(vec![
                Value::UInt32(uid),
                Value::string(returns),
                Value::string(name),
                Value::string(params),
                Value::string(""),
                Value::List(Type::Tuple(vec![Type::String, Type::String]), vec![]),
                Value::string(""),
            ]),
        )
    };
    let signal = |&(uid, name, sig): &(u32, &str, &str)| {
        (
            Value::UInt32(uid),
            Value::Tuple(vec![
                Value::UInt32(uid),
                Value::string(name),
                Value::string(sig),
            ]),
        )
    };
    let t = ty(META_OBJECT);
    let Type::Tuple(fields) = &t else {
        return Value::Void;
    };
    let map_types = |i: usize| match &fields[i] {
        Type::Map(k, v) => ((**k).clone(), (**v).clone()),
        _ => (Type::Void, Type::Void),
    };
    let (mk, mv) = map_types(0);
    let (sk, sv) = map_types(1);
    let (pk, pv) = map_types(2);
    Value::Tuple(vec![
        Value::Map(mk, mv, methods.iter().map(method).collect()),
        Value::Map(sk, sv, signals.iter().map(signal).collect()),
        Value::Map(pk, pv, vec![]),
        Value::string(""),
    ])
}

/// Strings of a names argument: one string, or a list of them (dynamic or not).
fn strings(v: &Value) -> Option<Vec<String>> {
    if let Some(s) = v.as_str() {
        return Some(vec![s.to_owned()]);
    }
    v.as_list()?
        .iter()
        .map(|x| x.as_str().map(str::to_owned))
        .collect()
}

/// Numbers of an angles or times argument per joint: a number, a list, or a list of lists.
fn series(v: &Value, joints: usize) -> Option<Vec<Vec<f32>>> {
    if let Some(x) = v.as_f64() {
        return Some(vec![vec![x as f32]; joints]);
    }
    let items = v.as_list()?;
    if items.iter().all(|x| x.as_f64().is_some()) {
        let flat: Vec<f32> = items
            .iter()
            .filter_map(|x| x.as_f64())
            .map(|x| x as f32)
            .collect();
        return Some(if joints == 1 {
            vec![flat]
        } else {
            flat.into_iter().map(|x| vec![x]).collect()
        });
    }
    items
        .iter()
        .map(|row| {
            if let Some(x) = row.as_f64() {
                return Some(vec![x as f32]);
            }
            row.as_list()?
                .iter()
                .map(|x| x.as_f64().map(|x| x as f32))
                .collect()
        })
        .collect()
}

impl Robot {
    /// A robot standing still, asleep, its legs at 0 rad, serving `endpoint`; motion runs at
    /// `speed` times real time.
    pub fn new(endpoint: &str, speed: f64) -> Robot {
        let joints = LEG_LIMITS
            .iter()
            .map(|&(name, min, max, speed)| {
                (
                    name.to_owned(),
                    Joint {
                        min,
                        max,
                        speed,
                        angle: 0.0_f32.clamp(min, max),
                        stiffness: 0.0,
                    },
                )
            })
            .collect();
        Robot {
            joints,
            awake: false,
            started: Instant::now(),
            speed: if speed > 0.0 { speed } else { 1.0 },
            log: Vec::new(),
            stall_after: None,
            motion_calls: 0,
            endpoint: endpoint.to_owned(),
            watcher: None,
        }
    }

    /// Has `watcher` called whenever a joint motion starts.
    pub fn watch_motions(&mut self, watcher: MotionWatcher) {
        self.watcher = Some(watcher);
    }

    /// Stalls the robot after `calls` more ALMotion calls (0: at once): from then on it
    /// takes every motion call and never answers, as a hung NAOqi does. `None` un-stalls.
    pub fn stall_after(&mut self, calls: Option<u64>) {
        self.stall_after = calls.map(|c| self.motion_calls + c);
    }

    /// Every command so far.
    pub fn log(&self) -> &[Command] {
        &self.log
    }

    /// A joint's current angle, rad.
    pub fn angle(&self, joint: &str) -> Option<f32> {
        self.joints.get(joint).map(|j| j.angle)
    }

    fn service_info(&self, name: &str, id: u32) -> Value {
        Value::Tuple(vec![
            Value::string(name),
            Value::UInt32(id),
            Value::string(MACHINE_ID),
            Value::UInt32(std::process::id()),
            Value::List(Type::String, vec![Value::string(&self.endpoint)]),
            Value::string(format!("hw-sim-session-{id}")),
            Value::String(vec![id as u8; 20]),
        ])
    }

    /// Answers one call on `(service, object, action)` with `payload`.
    pub fn call(&mut self, service: u32, object: u32, action: u32, payload: &[u8]) -> Answer {
        let now = Duration::ZERO;
        let reply = |v: Value| Answer::Reply(v.to_bytes(), now);
        match (service, object, action) {
            (0, 0, 8) => {
                let capabilities = [
                    "ClientServerSocket",
                    "MessageFlags",
                    "MetaObjectCache",
                    "RemoteCancelableCalls",
                ];
                let mut pairs: Vec<(Value, Value)> = capabilities
                    .iter()
                    .map(|c| (Value::string(*c), Value::dynamic(Value::Bool(false))))
                    .collect();
                pairs.push((
                    Value::string("__qi_auth_state"),
                    Value::dynamic(Value::UInt32(3)),
                ));
                reply(Value::Map(Type::String, Type::Dynamic, pairs))
            }
            (_, _, 0) | (_, _, 8) => reply(Value::UInt64(u64::from(action) + 1)),
            (_, _, 1) => reply(Value::Void),
            (1, 1, 2) => {
                let methods: Vec<_> = OBJECT_METHODS
                    .iter()
                    .chain(&DIRECTORY_METHODS)
                    .copied()
                    .collect();
                reply(meta_object(
                    &methods,
                    &[
                        (106, "serviceAdded", "(Is)"),
                        (107, "serviceRemoved", "(Is)"),
                    ],
                ))
            }
            (MOTION_ID, 1, 2) => {
                let methods: Vec<_> = OBJECT_METHODS
                    .iter()
                    .chain(&MOTION_METHODS)
                    .copied()
                    .collect();
                reply(meta_object(&methods, &[]))
            }
            (1, 1, 108) => reply(Value::string(MACHINE_ID)),
            (1, 1, 101) => reply(Value::List(
                ty(SERVICE_INFO),
                vec![
                    self.service_info("ServiceDirectory", 1),
                    self.service_info("ALMotion", MOTION_ID),
                ],
            )),
            (1, 1, 100) => match Value::decode(&Type::String, payload, &Limits::default()) {
                Ok(v) if v.as_str() == Some("ALMotion") => {
                    reply(self.service_info("ALMotion", MOTION_ID))
                }
                Ok(v) if v.as_str() == Some("ServiceDirectory") => {
                    reply(self.service_info("ServiceDirectory", 1))
                }
                Ok(v) => Answer::Error(format!(
                    "Cannot find service '{}'",
                    v.as_str().unwrap_or("?")
                )),
                Err(e) => Answer::Error(format!("ServiceDirectory.service: bad argument: {e}")),
            },
            (MOTION_ID, 1, uid) => match MOTION_METHODS.iter().find(|m| m.0 == uid) {
                Some(&(_, name, params, _)) => self.motion(name, params, payload),
                None => Answer::Error(format!("ALMotion has no method {uid}")),
            },
            _ => Answer::Error(format!("no object {service}.{object} with action {action}")),
        }
    }

    fn logged(&mut self, call: String, answer: Answer) -> Answer {
        let (accepted, error) = match &answer {
            Answer::Reply(..) => (true, None),
            Answer::Error(e) => (false, Some(e.clone())),
            Answer::Silence => (false, Some("stalled: never answered".into())),
        };
        self.log.push(Command {
            at_s: self.started.elapsed().as_secs_f64(),
            call,
            accepted,
            error,
        });
        answer
    }

    /// The joints a name stands for: a joint, a chain or the body.
    fn resolve(&self, name: &str) -> Option<Vec<String>> {
        if self.joints.contains_key(name) {
            return Some(vec![name.to_owned()]);
        }
        let (_, prefix) = CHAINS.iter().find(|(chain, _)| *chain == name)?;
        Some(
            self.joints
                .keys()
                .filter(|j| j.starts_with(prefix))
                .cloned()
                .collect(),
        )
    }

    fn motion(&mut self, name: &str, params: &str, payload: &[u8]) -> Answer {
        let what = format!("ALMotion.{name}{params}");
        if self.stall_after.is_some_and(|n| self.motion_calls >= n) {
            return self.logged(format!("{what} (stalled: no answer)"), Answer::Silence);
        }
        self.motion_calls += 1;
        let args = match Value::decode(&ty(params), payload, &Limits::default()) {
            Ok(v) => v,
            Err(e) => {
                return self.logged(
                    what.clone(),
                    Answer::Error(format!("{what}: invalid arguments: {e}")),
                );
            }
        };
        let a = args.as_tuple().unwrap_or_default().to_vec();
        let text = format!("{what} {}", args);
        let answer = self
            .motion_answer(name, &a)
            .unwrap_or_else(|e| Answer::Error(format!("{what}: {e}")));
        if matches!(answer, Answer::Reply(..))
            && JOINT_MOTIONS.contains(&name)
            && let Some(MotionWatcher(watch)) = &mut self.watcher
        {
            watch();
        }
        self.logged(text, answer)
    }

    fn motion_answer(&mut self, name: &str, a: &[Value]) -> Result<Answer, Refused> {
        match name {
            "wakeUp" => {
                self.awake = true;
                self.joints.values_mut().for_each(|j| j.stiffness = 1.0);
                done(Value::Void, 1.0 / self.speed)
            }
            "rest" => {
                self.awake = false;
                self.joints.values_mut().for_each(|j| {
                    j.stiffness = 0.0;
                    j.angle = 0.0_f32.clamp(j.min, j.max);
                });
                done(Value::Void, 1.0 / self.speed)
            }
            "robotIsWakeUp" => done(Value::Bool(self.awake), 0.0),
            "setStiffnesses" | "stiffnessInterpolation" => self.stiffnesses(name, a),
            "angleInterpolation" => self.angle_interpolation(a),
            "angleInterpolationWithSpeed" | "setAngles" => self.set_angles(name, a),
            "getAngles" => self.angles(a),
            "getLimits" => self.limits(a),
            _ => Err(Refused("not simulated".into())),
        }
    }

    /// `setStiffnesses(names, stiffnesses)`, `stiffnessInterpolation(names, stiffnesses,
    /// times)`.
    fn stiffnesses(&mut self, name: &str, a: &[Value]) -> Result<Answer, Refused> {
        let names = self.joint_names(&a[0])?;
        let values = series(&a[1], names.len()).ok_or("stiffnesses are not numbers")?;
        for (joint, v) in names.iter().zip(values.iter().cycle()) {
            let s = *v.last().ok_or("empty stiffness")?;
            if !(0.0..=1.0).contains(&s) {
                return Err(Refused(format!("stiffness {s} outside [0, 1]")));
            }
            if let Some(j) = self.joints.get_mut(joint) {
                j.stiffness = s;
            }
        }
        let duration = if name == "stiffnessInterpolation" {
            series(&a[2], names.len())
                .and_then(|t| t.iter().filter_map(|r| r.last().copied()).reduce(f32::max))
                .unwrap_or(0.0)
        } else {
            0.0
        };
        done(Value::Void, f64::from(duration) / self.speed)
    }

    /// `angleInterpolation(names, angles, times, absolute)`: every step within the joint's
    /// range and speed from where it is, the robot awake.
    fn angle_interpolation(&mut self, a: &[Value]) -> Result<Answer, Refused> {
        let names = self.joint_names(&a[0])?;
        let angles = series(&a[1], names.len()).ok_or("angles are not numbers")?;
        let times = series(&a[2], names.len()).ok_or("times are not numbers")?;
        if angles.len() != names.len() || times.len() != names.len() {
            return Err(Refused(format!(
                "{} names, {} angle lists, {} time lists",
                names.len(),
                angles.len(),
                times.len()
            )));
        }
        let absolute = matches!(a.get(3), Some(Value::Bool(true)));
        let mut end = 0.0f32;
        let mut targets = Vec::new();
        for ((joint, path), when) in names.iter().zip(&angles).zip(&times) {
            if path.len() != when.len()
                || path.is_empty()
                || !when.windows(2).all(|w| w[0] < w[1])
                || when[0] <= 0.0
            {
                return Err(Refused(format!(
                    "{joint}: angles and times must pair up, times increasing from above 0"
                )));
            }
            let j = self.joints[joint];
            let mut from = j.angle;
            let mut t0 = 0.0;
            for (&target, &t) in path.iter().zip(when) {
                let target = if absolute { target } else { from + target };
                if !(j.min..=j.max).contains(&target) {
                    return Err(Refused(format!(
                        "{joint} angle {target} outside [{}, {}]",
                        j.min, j.max
                    )));
                }
                let speed = (target - from).abs() / (t - t0);
                if speed > j.speed * 1.0001 {
                    return Err(Refused(format!(
                        "{joint} speed {speed} rad/s above its limit {}",
                        j.speed
                    )));
                }
                from = target;
                t0 = t;
            }
            end = end.max(t0);
            targets.push((joint.clone(), from));
        }
        if !self.awake {
            return Err(Refused("the robot is not awake (call wakeUp first)".into()));
        }
        let reply = done(Value::Void, f64::from(end) / self.speed)?;
        for (joint, angle) in targets {
            if let Some(j) = self.joints.get_mut(&joint) {
                j.angle = angle;
            }
        }
        Ok(reply)
    }

    /// `angleInterpolationWithSpeed` (blocks for the motion) and `setAngles` (does not).
    fn set_angles(&mut self, name: &str, a: &[Value]) -> Result<Answer, Refused> {
        let names = self.joint_names(&a[0])?;
        let angles = series(&a[1], names.len()).ok_or("angles are not numbers")?;
        let fraction = a[2].as_f64().ok_or("speed fraction is not a number")? as f32;
        if !(fraction > 0.0 && fraction <= 1.0) {
            return Err(Refused(format!("speed fraction {fraction} outside (0, 1]")));
        }
        let mut duration = 0.0f32;
        for (joint, path) in names.iter().zip(&angles) {
            let target = *path.last().ok_or("empty angle list")?;
            let j = self.joints[joint];
            if !(j.min..=j.max).contains(&target) {
                return Err(Refused(format!(
                    "{joint} angle {target} outside [{}, {}]",
                    j.min, j.max
                )));
            }
            duration = duration.max((target - j.angle).abs() / (j.speed * fraction));
        }
        let blocking = name == "angleInterpolationWithSpeed";
        let reply = done(
            Value::Void,
            if blocking {
                f64::from(duration) / self.speed
            } else {
                0.0
            },
        )?;
        for (joint, path) in names.iter().zip(&angles) {
            if let (Some(j), Some(&t)) = (self.joints.get_mut(joint), path.last()) {
                j.angle = t;
            }
        }
        Ok(reply)
    }

    /// `getAngles(names)`.
    fn angles(&self, a: &[Value]) -> Result<Answer, Refused> {
        let names = self.joint_names(&a[0])?;
        let angles = names
            .iter()
            .map(|n| Value::Float(self.joints[n].angle))
            .collect();
        done(Value::List(Type::Float, angles), 0.0)
    }

    /// `getLimits(name)`: `[[min, max, speed, torque]]` per joint of a joint or chain.
    fn limits(&self, a: &[Value]) -> Result<Answer, Refused> {
        let joint = a[0].as_str().ok_or("name is not a string")?;
        let names = self
            .resolve(joint)
            .ok_or_else(|| Refused(format!("unknown joint or chain {joint:?}")))?;
        let rows = names
            .iter()
            .map(|n| {
                let j = self.joints[n];
                Value::List(
                    Type::Float,
                    vec![
                        Value::Float(j.min),
                        Value::Float(j.max),
                        Value::Float(j.speed),
                        Value::Float(1.0),
                    ],
                )
            })
            .collect();
        done(
            Value::dynamic(Value::List(Type::List(Box::new(Type::Float)), rows)),
            0.0,
        )
    }

    fn joint_names(&self, v: &Value) -> Result<Vec<String>, Refused> {
        let names = strings(v).ok_or_else(|| Refused("names are not strings".into()))?;
        let mut out = Vec::new();
        for n in names {
            out.extend(
                self.resolve(&n)
                    .ok_or_else(|| Refused(format!("unknown joint or chain {n:?}")))?,
            );
        }
        Ok(out)
    }
}

/// A running fake NAO: its robot, shared with every connection.
pub type SharedRobot = Arc<Mutex<Robot>>;

/// Serves `robot` on `listener` until the process ends: one thread per connection.
pub fn serve(listener: TcpListener, robot: SharedRobot) {
    let connections = AtomicU64::new(0);
    for stream in listener.incoming().flatten() {
        connections.fetch_add(1, Ordering::Relaxed);
        let robot = Arc::clone(&robot);
        let _ = std::thread::Builder::new()
            .name("fake-nao-connection".into())
            .spawn(move || connection(stream, &robot));
    }
}

/// Serves `robot` on `listener` over TLS with `config` (NAOqi 2.9's `tcps://`): one thread
/// per connection, each beginning with the handshake.
pub fn serve_tls(
    listener: TcpListener,
    robot: SharedRobot,
    config: Arc<contingency_drivers::tls::server::ServerConfig>,
) {
    for stream in listener.incoming().flatten() {
        let (robot, config) = (Arc::clone(&robot), Arc::clone(&config));
        let _ = std::thread::Builder::new()
            .name("fake-nao-tls".into())
            .spawn(move || {
                let _ = stream.set_nodelay(true);
                if let Ok((reader, writer)) =
                    contingency_drivers::tls::server::accept(&config, stream)
                {
                    serve_stream(
                        Box::new(reader),
                        Box::new(writer),
                        &robot,
                        &AtomicBool::new(false),
                    );
                }
            });
    }
}

/// A self-signed certificate for `names` (host names or addresses) and its PKCS #8 key, both
/// DER: a fake NAO's TLS identity, new at every start, as a robot's is its own.
pub fn self_signed(names: Vec<String>) -> Result<(Vec<u8>, Vec<u8>), rcgen::Error> {
    let made = rcgen::generate_simple_self_signed(names)?;
    Ok((made.cert.der().to_vec(), made.signing_key.serialize_der()))
}

fn send(writer: &Mutex<Box<dyn Write + Send>>, header: HeaderRepr, payload: &[u8]) {
    let mut message = header.to_bytes().to_vec();
    message.extend_from_slice(payload);
    let mut w = writer.lock().unwrap_or_else(PoisonError::into_inner);
    let _ = w.write_all(&message).and_then(|()| w.flush());
}

fn connection(stream: TcpStream, robot: &SharedRobot) {
    let _ = stream.set_nodelay(true);
    let Ok(writer) = stream.try_clone() else {
        return;
    };
    serve_stream(
        Box::new(stream),
        Box::new(writer),
        robot,
        &AtomicBool::new(false),
    );
}

/// Serves `robot` on one byte stream (a TCP connection, the master side of a pty) until it
/// ends or `stop` is set (noticed when a read times out; reads that time out, a serial
/// port's, are otherwise waited through).
pub fn serve_stream(
    mut reader: Box<dyn Read + Send>,
    writer: Box<dyn Write + Send>,
    robot: &SharedRobot,
    stop: &AtomicBool,
) {
    let writer = Arc::new(Mutex::new(writer));
    read_messages(&mut reader, stop, |header, payload| {
        if header.kind != MessageType::Call {
            return;
        }
        let answer = robot.lock().unwrap_or_else(PoisonError::into_inner).call(
            header.service,
            header.object,
            header.action,
            payload,
        );
        let writer = Arc::clone(&writer);
        let _ = std::thread::Builder::new()
            .name("fake-nao-call".into())
            .spawn(move || {
                let (kind, body, delay) = match answer {
                    Answer::Reply(body, delay) => (MessageType::Reply, body, delay),
                    Answer::Error(text) => (
                        MessageType::Error,
                        Value::dynamic(Value::string(text)).to_bytes(),
                        Duration::ZERO,
                    ),
                    Answer::Silence => return,
                };
                std::thread::sleep(delay);
                let reply = HeaderRepr {
                    kind,
                    flags: Flags::empty(),
                    size: body.len() as u32,
                    ..header
                };
                send(&writer, reply, &body);
            });
    });
}

/// Why the fake NAO refuses a call: the text of the qi Error it answers with, as NAOqi
/// words its own.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Refused(String);

impl From<&str> for Refused {
    fn from(why: &str) -> Refused {
        Refused(why.to_owned())
    }
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The reply to a motion call, sent once the motion's `seconds` (of simulated time, already
/// divided by the speed) have passed. A motion longer than an hour is refused rather than
/// slept through (or, beyond what a Duration holds, panicked on).
fn done(v: Value, seconds: f64) -> Result<Answer, Refused> {
    match Duration::try_from_secs_f64(seconds.max(0.0)) {
        Ok(t) if t <= Duration::from_secs(3600) => Ok(Answer::Reply(v.to_bytes(), t)),
        _ => Err(Refused(format!(
            "motion of {seconds} s is longer than an hour"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(values: Vec<Value>) -> Vec<u8> {
        Value::Tuple(values).to_bytes()
    }

    fn kick(angle: f32, time: f32) -> Vec<u8> {
        let d = |v: Value| Value::dynamic(v);
        args(vec![
            d(Value::List(
                Type::Dynamic,
                vec![d(Value::string("RKneePitch"))],
            )),
            d(Value::List(
                Type::Dynamic,
                vec![d(Value::List(Type::Dynamic, vec![d(Value::Float(angle))]))],
            )),
            d(Value::List(
                Type::Dynamic,
                vec![d(Value::List(Type::Dynamic, vec![d(Value::Float(time))]))],
            )),
            Value::Bool(true),
        ])
    }

    #[test]
    fn every_table_signature_parses() {
        for (_, _, p, r) in MOTION_METHODS
            .iter()
            .chain(&OBJECT_METHODS)
            .chain(&DIRECTORY_METHODS)
        {
            assert!(Type::parse(p).is_ok() && Type::parse(r).is_ok(), "{p} {r}");
        }
    }

    #[test]
    fn a_kick_blocks_for_its_motion_time_and_moves_the_joint() {
        let mut robot = Robot::new("tcp://127.0.0.1:1", 2.0);
        assert!(matches!(robot.call(2, 1, 100, &[]), Answer::Reply(..)));
        match robot.call(2, 1, 105, &kick(1.2, 0.6)) {
            Answer::Reply(_, d) => assert!((d.as_secs_f64() - 0.3).abs() < 1e-6, "{d:?}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(robot.angle("RKneePitch"), Some(1.2));
        assert!(robot.log().iter().all(|c| c.accepted));
    }

    #[test]
    fn nan_angles_and_endless_motions_are_refused() {
        let mut robot = Robot::new("tcp://127.0.0.1:1", 1.0);
        robot.call(2, 1, 100, &[]);
        assert!(matches!(
            robot.call(2, 1, 105, &kick(f32::NAN, 1.0)),
            Answer::Error(_)
        ));
        assert!(matches!(
            robot.call(2, 1, 105, &kick(0.5, 1e30)),
            Answer::Error(_)
        ));
        assert_eq!(robot.angle("RKneePitch"), Some(0.0));
    }

    #[test]
    fn out_of_limit_and_malformed_commands_are_refused_and_logged() {
        let mut robot = Robot::new("tcp://127.0.0.1:1", 1.0);
        robot.call(2, 1, 100, &[]);
        match robot.call(2, 1, 105, &kick(2.5, 1.0)) {
            Answer::Error(e) => assert!(
                e.contains("RKneePitch angle 2.5 outside [-0.103083, 2.120198]"),
                "{e}"
            ),
            other => panic!("{other:?}"),
        }
        match robot.call(2, 1, 105, &[1, 2, 3]) {
            Answer::Error(e) => assert!(e.contains("invalid arguments"), "{e}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(robot.angle("RKneePitch"), Some(0.0));
        let refused: Vec<_> = robot.log().iter().filter(|c| !c.accepted).collect();
        assert_eq!(refused.len(), 2);
    }
}
