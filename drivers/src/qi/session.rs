//! A qi session on a connection: authenticate, look services up, read their meta-objects and
//! resolve methods by name and signature (ids differ between NAOqi versions; methods are
//! overloaded).

use super::connection::{CallError, Connection, Target};
use contingency_protocol::qi::{Type, Value};
use std::collections::BTreeMap;
use std::time::Duration;

/// Credentials for robots that ask for them (NAOqi 2.9). Read from the environment
/// (`CONTINGENCY_NAO_USER`, `CONTINGENCY_NAO_TOKEN`) or from the file named by
/// `CONTINGENCY_NAO_CREDENTIALS` (user on the first line, token on the second); never from
/// the command line, and never printed (`Debug` hides the token).
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    /// User name.
    pub user: String,
    token: String,
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Credentials")
            .field("user", &self.user)
            .field("token", &"<hidden>")
            .finish()
    }
}

impl Credentials {
    /// Credentials from the environment or the credentials file, if any are configured.
    pub fn from_environment() -> Result<Option<Credentials>, SessionError> {
        if let (Ok(user), Ok(token)) = (
            std::env::var("CONTINGENCY_NAO_USER"),
            std::env::var("CONTINGENCY_NAO_TOKEN"),
        ) {
            return Ok(Some(Credentials { user, token }));
        }
        let Some(path) = std::env::var_os("CONTINGENCY_NAO_CREDENTIALS") else {
            return Ok(None);
        };
        let path = std::path::PathBuf::from(path);
        warn_if_shared(&path);
        let text = std::fs::read_to_string(&path).map_err(|e| SessionError::CredentialsRead {
            path: path.clone(),
            source: std::sync::Arc::new(e),
        })?;
        let mut lines = text.lines();
        match (lines.next(), lines.next()) {
            (Some(user), Some(token)) if !user.is_empty() && !token.is_empty() => {
                Ok(Some(Credentials {
                    user: user.trim().to_owned(),
                    token: token.trim().to_owned(),
                }))
            }
            _ => Err(SessionError::CredentialsFormat { path }),
        }
    }
}

/// Warns (without the file's content) when the credentials file can be read by others.
fn warn_if_shared(path: &std::path::Path) {
    use std::os::unix::fs::PermissionsExt;
    if let Ok(m) = std::fs::metadata(path)
        && m.permissions().mode() & 0o077 != 0
    {
        tracing::warn!(
            "the credentials file {} can be read by others (mode {:o}): chmod 600 it",
            path.display(),
            m.permissions().mode() & 0o777
        );
    }
}

/// Why a session could not be set up.
#[derive(Debug, Clone, thiserror::Error)]
pub enum SessionError {
    /// A call failed.
    #[error(transparent)]
    Call(#[from] CallError),
    /// The robot refused the authentication.
    #[error("{endpoint}: authentication refused (state {state})")]
    Refused {
        /// The peer.
        endpoint: String,
        /// `__qi_auth_state` as sent.
        state: f64,
    },
    /// The credentials file could not be read.
    #[error("credentials: cannot read {path}: {source}")]
    CredentialsRead {
        /// `CONTINGENCY_NAO_CREDENTIALS`.
        path: std::path::PathBuf,
        /// What the system said.
        source: std::sync::Arc<std::io::Error>,
    },
    /// The credentials file is not two lines.
    #[error("credentials: {path} must hold the user on its first line and the token on its second")]
    CredentialsFormat {
        /// `CONTINGENCY_NAO_CREDENTIALS`.
        path: std::path::PathBuf,
    },
    /// A service is not registered.
    #[error("{endpoint}: no service {name:?}")]
    NoService {
        /// The peer.
        endpoint: String,
        /// The service asked for.
        name: String,
    },
    /// A method with that name and parameter signature is not offered.
    #[error("{service} has no method {name}{signature}; it offers {offered}")]
    NoMethod {
        /// The service.
        service: String,
        /// Method name.
        name: String,
        /// Parameter signature looked for.
        signature: String,
        /// The overloads it does offer under that name (or "none").
        offered: String,
    },
    /// A reply whose shape is not the protocol's.
    #[error("{what}: unexpected reply {detail}")]
    Malformed {
        /// What was asked.
        what: String,
        /// What came.
        detail: String,
    },
}

/// A method of a service: its id and signatures.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Method {
    /// Action id.
    pub uid: u32,
    /// Name.
    pub name: String,
    /// Parameter signature, e.g. `(mmmb)`.
    pub parameters: String,
    /// Return signature.
    pub returns: String,
}

/// A service resolved on the robot: its id and its methods.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Service {
    /// Name.
    pub name: String,
    /// Service id.
    pub id: u32,
    /// Methods by uid.
    pub methods: BTreeMap<u32, Method>,
}

impl Method {
    /// Whether arguments of the tuple signature `parameters` can be passed to this method: the
    /// same number of them, each of the method's own type or taken by a dynamic `m`, which
    /// holds any value.
    pub fn accepts(&self, parameters: &str) -> bool {
        match (Type::parse(&self.parameters), Type::parse(parameters)) {
            (Ok(Type::Tuple(own)), Ok(Type::Tuple(given))) => {
                own.len() == given.len()
                    && own
                        .iter()
                        .zip(&given)
                        .all(|(o, g)| o == g || *o == Type::Dynamic)
            }
            _ => false,
        }
    }

    /// `args` as this method takes them: an argument that a dynamic parameter takes is sent
    /// as a dynamic value (its signature, then its bytes), as libqi converts it.
    pub fn adapt(&self, args: &[Value]) -> Vec<Value> {
        let own = match Type::parse(&self.parameters) {
            Ok(Type::Tuple(own)) => own,
            _ => Vec::new(),
        };
        args.iter()
            .enumerate()
            .map(|(i, a)| {
                let wrap = own.get(i) == Some(&Type::Dynamic) && !matches!(a, Value::Dynamic(_));
                if wrap {
                    Value::dynamic(a.clone())
                } else {
                    a.clone()
                }
            })
            .collect()
    }
}

impl Service {
    /// The method `name` for arguments of the tuple signature `parameters`, resolved as libqi
    /// resolves a call: the overload with exactly that signature, otherwise the one overload
    /// that [accepts](Method::accepts) those arguments (a robot may bind `getLimits::(m)`
    /// where NAOqi binds `getLimits::(s)`). The choice is logged. None, or more than one that
    /// accepts them, is an error naming the overloads offered.
    pub fn method(&self, name: &str, parameters: &str) -> Result<&Method, SessionError> {
        let named: Vec<&Method> = self.methods.values().filter(|m| m.name == name).collect();
        if let Some(exact) = named.iter().find(|m| m.parameters == parameters) {
            return Ok(exact);
        }
        let accepting: Vec<&&Method> = named.iter().filter(|m| m.accepts(parameters)).collect();
        if let [only] = accepting.as_slice() {
            tracing::info!(
                service = %self.name,
                "no {name}{parameters}: calling {name}{} instead",
                only.parameters
            );
            return Ok(only);
        }
        let offered: Vec<String> = named
            .iter()
            .map(|m| format!("{}{}", m.name, m.parameters))
            .collect();
        Err(SessionError::NoMethod {
            service: self.name.clone(),
            name: name.to_owned(),
            signature: parameters.to_owned(),
            offered: if offered.is_empty() {
                "none".to_owned()
            } else {
                offered.join(", ")
            },
        })
    }

    /// The call target of `method` on this service's main object.
    pub fn target(&self, method: &Method) -> Target {
        Target {
            service: self.id,
            object: 1,
            action: method.uid,
        }
    }
}

/// ServiceDirectory's well-known ids.
const AUTHENTICATE: Target = Target {
    service: 0,
    object: 0,
    action: 8,
};
const SERVICE_DIRECTORY: u32 = 1;
const SD_SERVICE: u32 = 100;
const SD_SERVICES: u32 = 101;
const META_OBJECT: u32 = 2;

/// ServiceInfo, with its older six-field form.
const SERVICE_INFO: &str = "(sIsI[s]ss)";
const SERVICE_INFO_OLD: &str = "(sIsI[s]s)";
/// MetaObject without its annotations.
const META_OBJECT_SIGNATURE: &str = "({I(Issss[(ss)]s)}{I(Iss)}{I(Iss)}s)";

fn parse(signature: &str) -> Type {
    // The signatures above are constants of this module, checked by its tests.
    Type::parse(signature).unwrap_or(Type::Void)
}

/// Sends the authenticate call: our capability map (with credentials when configured), and
/// checks `__qi_auth_state` of the answer (3 done; 2 continue, accepted as done when no token
/// follows; 1 refused).
pub fn authenticate(
    connection: &Connection,
    credentials: Option<&Credentials>,
    timeout: Duration,
) -> Result<(), SessionError> {
    let mut capabilities: Vec<(Value, Value)> = [
        "ClientServerSocket",
        "MessageFlags",
        "MetaObjectCache",
        "RemoteCancelableCalls",
    ]
    .iter()
    .map(|name| (Value::string(*name), Value::dynamic(Value::Bool(false))))
    .collect();
    if let Some(c) = credentials {
        capabilities.push((
            Value::string("auth_user"),
            Value::dynamic(Value::string(&c.user)),
        ));
        capabilities.push((
            Value::string("auth_token"),
            Value::dynamic(Value::string(&c.token)),
        ));
    }
    let map = Value::Map(Type::String, Type::Dynamic, capabilities);
    let what = "authenticate";
    let reply = connection.call(AUTHENTICATE, &[map], &parse("{sm}"), timeout, what)?;
    let state = reply
        .as_map()
        .and_then(|pairs| {
            pairs
                .iter()
                .find(|(k, _)| k.as_str() == Some("__qi_auth_state"))
                .and_then(|(_, v)| v.as_f64())
        })
        // A server without authentication answers with its capabilities only.
        .unwrap_or(3.0);
    if state == 1.0 {
        return Err(SessionError::Refused {
            endpoint: connection.endpoint().to_owned(),
            state,
        });
    }
    Ok(())
}

/// Looks `name` up on the ServiceDirectory and reads its meta-object.
pub fn service(
    connection: &Connection,
    name: &str,
    timeout: Duration,
) -> Result<Service, SessionError> {
    let what = format!("ServiceDirectory.service({name:?})");
    let target = Target {
        service: SERVICE_DIRECTORY,
        object: 1,
        action: SD_SERVICE,
    };
    let raw = connection
        .call_raw(target, &Value::string(name).to_bytes(), timeout, &what)
        .map_err(|e| match e {
            CallError::Remote { .. } => SessionError::NoService {
                endpoint: connection.endpoint().to_owned(),
                name: name.to_owned(),
            },
            other => other.into(),
        })?;
    let limits = contingency_protocol::qi::Limits::default();
    let info = Value::decode(&parse(SERVICE_INFO), &raw, &limits)
        .or_else(|_| Value::decode(&parse(SERVICE_INFO_OLD), &raw, &limits))
        .map_err(|e| SessionError::Malformed {
            what: what.clone(),
            detail: e.to_string(),
        })?;
    let fields = info.as_tuple().unwrap_or_default();
    let id = fields.get(1).and_then(Value::as_f64).unwrap_or(0.0) as u32;
    if id == 0 {
        return Err(SessionError::NoService {
            endpoint: connection.endpoint().to_owned(),
            name: name.to_owned(),
        });
    }
    let what = format!("{name}.metaObject(0)");
    let meta = connection.call(
        Target {
            service: id,
            object: 1,
            action: META_OBJECT,
        },
        &[Value::UInt32(0)],
        &parse(META_OBJECT_SIGNATURE),
        timeout,
        &what,
    )?;
    let malformed = |detail: &str| SessionError::Malformed {
        what: what.clone(),
        detail: detail.to_owned(),
    };
    let methods = meta
        .as_tuple()
        .and_then(|f| f.first())
        .and_then(Value::as_map)
        .ok_or_else(|| malformed("without a method map"))?;
    let mut by_uid = BTreeMap::new();
    for (_, m) in methods {
        let f = m
            .as_tuple()
            .ok_or_else(|| malformed("method is not a tuple"))?;
        let text = |i: usize| {
            f.get(i)
                .and_then(Value::as_str)
                .unwrap_or_default()
                .to_owned()
        };
        let uid = f.first().and_then(Value::as_f64).unwrap_or(0.0) as u32;
        by_uid.insert(
            uid,
            Method {
                uid,
                returns: text(1),
                name: text(2),
                parameters: text(3),
            },
        );
    }
    Ok(Service {
        name: name.to_owned(),
        id,
        methods: by_uid,
    })
}

/// The names of the services registered on the robot.
pub fn services(connection: &Connection, timeout: Duration) -> Result<Vec<String>, SessionError> {
    let what = "ServiceDirectory.services()";
    let target = Target {
        service: SERVICE_DIRECTORY,
        object: 1,
        action: SD_SERVICES,
    };
    let raw = connection.call_raw(target, &[], timeout, what)?;
    let limits = contingency_protocol::qi::Limits::default();
    let list = Value::decode(&parse(&format!("[{SERVICE_INFO}]")), &raw, &limits)
        .or_else(|_| Value::decode(&parse(&format!("[{SERVICE_INFO_OLD}]")), &raw, &limits))
        .map_err(|e| SessionError::Malformed {
            what: what.to_owned(),
            detail: e.to_string(),
        })?;
    Ok(list
        .as_list()
        .unwrap_or_default()
        .iter()
        .filter_map(|s| s.as_tuple()?.first()?.as_str().map(str::to_owned))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_protocol_signatures_parse() {
        for s in [
            SERVICE_INFO,
            SERVICE_INFO_OLD,
            META_OBJECT_SIGNATURE,
            "{sm}",
        ] {
            assert!(Type::parse(s).is_ok(), "{s}");
        }
    }

    #[test]
    fn credentials_never_show_their_token() {
        let c = Credentials {
            user: "nao".into(),
            token: "secret-token".into(),
        };
        assert!(!format!("{c:?}").contains("secret"));
    }

    #[test]
    fn a_missing_overload_names_the_ones_offered() {
        let mut methods = BTreeMap::new();
        for (uid, params) in [(100, "(mmf)"), (101, "(mm[f])")] {
            methods.insert(
                uid,
                Method {
                    uid,
                    name: "setAngles".into(),
                    parameters: params.into(),
                    returns: "v".into(),
                },
            );
        }
        let s = Service {
            name: "ALMotion".into(),
            id: 2,
            methods,
        };
        assert_eq!(s.method("setAngles", "(mm[f])").unwrap().uid, 101);
        let err = s.method("setAngles", "(sf)").unwrap_err().to_string();
        assert_eq!(
            err,
            "ALMotion has no method setAngles(sf); it offers setAngles(mmf), setAngles(mm[f])"
        );
    }

    fn service(overloads: &[(u32, &str, &str)]) -> Service {
        let methods = overloads
            .iter()
            .map(|&(uid, name, parameters)| {
                let m = Method {
                    uid,
                    name: name.into(),
                    parameters: parameters.into(),
                    returns: "m".into(),
                };
                (uid, m)
            })
            .collect();
        Service {
            name: "ALMotion".into(),
            id: 2,
            methods,
        }
    }

    #[test]
    fn a_dynamic_overload_takes_arguments_of_any_type_as_libqi_does() {
        let s = service(&[(100, "getLimits", "(m)")]);
        let m = s.method("getLimits", "(s)").unwrap();
        assert_eq!(m.uid, 100);
        assert_eq!(
            m.adapt(&[Value::string("RKneePitch")]),
            vec![Value::dynamic(Value::string("RKneePitch"))]
        );
        // The exact overload wins, and its arguments go as they are.
        let s = service(&[(100, "getLimits", "(m)"), (101, "getLimits", "(s)")]);
        let m = s.method("getLimits", "(s)").unwrap();
        assert_eq!(m.uid, 101);
        assert_eq!(m.adapt(&[Value::string("x")]), vec![Value::string("x")]);
        // Wrong count, wrong type, or two that would do: refused.
        assert!(
            service(&[(1, "getLimits", "(mm)")])
                .method("getLimits", "(s)")
                .is_err()
        );
        assert!(
            service(&[(1, "getLimits", "(i)")])
                .method("getLimits", "(s)")
                .is_err()
        );
        let other_counts = service(&[(1, "f", "(m)"), (2, "f", "(mm)")]);
        assert_eq!(other_counts.method("f", "(s)").unwrap().uid, 1);
        let ambiguous = service(&[(1, "f", "(ms)"), (2, "f", "(sm)")]);
        let err = ambiguous.method("f", "(ss)").unwrap_err().to_string();
        assert!(err.contains("f(ms), f(sm)"), "{err}");
    }
}
