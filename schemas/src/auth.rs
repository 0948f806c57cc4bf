//! Who may join a run's bus (schemas/WIRE.md, "Security").
//!
//! zenoh's own means, nothing home-made:
//! - **user/password authentication** (zenoh's `usrpwd` extension: a challenge answered with
//!   an HMAC of the password, so the password itself never crosses the link). Each role
//!   joins as the zenoh user named after the role, with a password made for that role and
//!   that run; a session that cannot answer the challenge is refused before it can declare
//!   anything, so it can neither answer a call nor see one.
//! - **access control** on the orchestrator's session: the keys `dam/<run>/<role>/**` (the
//!   role's queryable, its replies, its liveliness token) are denied to every other role's
//!   user, so that one component cannot answer for another.
//!
//! The password reaches a component in its environment ([`PASSWORD_ENV`]), never on its
//! command line (`/proc/<pid>/cmdline` is world-readable; `/proc/<pid>/environ` only to its
//! owner). The listener's password dictionary is a 0600 file in a private (0700) temporary
//! folder, read by zenoh when the session opens and removed right after.

use std::fmt;
use std::io::Write;

/// The environment variable that carries a component's password.
pub const PASSWORD_ENV: &str = "DAM_BUS_PASSWORD";

/// Set to `1` in a component's environment: join without authentication. Only a caller
/// without authentication (the bus benchmark's `BENCH_AUTH=off`) can then talk to it: an
/// orchestrator refuses it. For measuring what authentication costs, nothing else.
pub const INSECURE_ENV: &str = "DAM_BUS_INSECURE";

/// The zenoh user the orchestrator authenticates as (to components that listen, `attach`).
pub const ORCHESTRATOR_USER: &str = "orchestrator";

/// A password given by a user (for `attach`) must be at least this long: the run's own
/// passwords are 64 hex digits (244 random bits).
pub const MIN_PASSWORD_CHARS: usize = 16;

#[derive(Debug, thiserror::Error)]
pub enum AuthError {
    #[error("no password in the environment variable DAM_BUS_PASSWORD: a component joins a run only with the credentials its orchestrator gives it (schemas/WIRE.md, Security)")]
    Missing,
    #[error("the password in DAM_BUS_PASSWORD {0}")]
    BadPassword(&'static str),
    #[error("the user name `{0}` must be letters, digits, '-' or '_'")]
    BadUser(String),
    #[error("writing the password dictionary: {0}")]
    Dictionary(std::io::Error),
}

/// A zenoh user and its password.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    pub user: String,
    pub password: String,
}

impl fmt::Debug for Credentials {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Credentials {{ user: {:?}, password: *** }}", self.user)
    }
}

impl Credentials {
    /// `user` with a fresh random password.
    pub fn generate(user: &str) -> Self {
        Credentials {
            user: user.to_string(),
            password: random_password(),
        }
    }

    /// `user` with the password of [`PASSWORD_ENV`].
    pub fn from_env(user: &str) -> Result<Self, AuthError> {
        let password = std::env::var(PASSWORD_ENV).map_err(|_| AuthError::Missing)?;
        Self::new(user, password)
    }

    pub fn new(user: &str, password: String) -> Result<Self, AuthError> {
        if !crate::keys::is_valid_chunk(user) {
            return Err(AuthError::BadUser(user.into()));
        }
        check_password(&password)?;
        Ok(Credentials {
            user: user.to_string(),
            password,
        })
    }
}

/// zenoh's dictionary is `user:password` lines, trimmed: a password must survive that.
fn check_password(p: &str) -> Result<(), AuthError> {
    if p.chars().count() < MIN_PASSWORD_CHARS {
        return Err(AuthError::BadPassword(
            "is shorter than 16 characters (the run's own passwords are 64 hex digits)",
        ));
    }
    if p.chars()
        .any(|c| c.is_whitespace() || c.is_control() || c == ':')
    {
        return Err(AuthError::BadPassword(
            "may not hold spaces, control characters or ':'",
        ));
    }
    Ok(())
}

/// 64 hex digits from two version-4 UUIDs (the operating system's random source): 244
/// random bits.
pub fn random_password() -> String {
    format!(
        "{}{}",
        uuid::Uuid::new_v4().simple(),
        uuid::Uuid::new_v4().simple()
    )
}

/// How a session joins the bus.
#[derive(Debug, Clone)]
pub enum Access {
    /// Authenticated (the default of every program of the project).
    Authenticated(Authenticated),
    /// No authentication: any process that reaches an endpoint joins. Only for
    /// measurements of what authentication costs (tests/examples/bench_bus.rs).
    Open,
}

/// The credentials of one session.
#[derive(Debug, Clone)]
pub struct Authenticated {
    /// What the session presents when it connects to a listener.
    pub credentials: Credentials,
    /// Who may connect to this session's listeners.
    pub accepts: Vec<Credentials>,
    /// `(run, roles)`: each role's keys `dam/<run>/<role>/**` are denied to the users of
    /// the other roles (zenoh access control on this session's links). None: no rules.
    pub reserved_keys: Option<(String, Vec<String>)>,
}

impl Access {
    /// A component of role `role`, password from [`PASSWORD_ENV`]: it presents
    /// `role:password`, and accepts only the orchestrator with the same password (a
    /// component that listens, for `attach`).
    pub fn component_from_env(role: &str) -> Result<Self, AuthError> {
        if std::env::var(INSECURE_ENV).is_ok_and(|v| v == "1") {
            return Ok(Access::Open);
        }
        let credentials = Credentials::from_env(role)?;
        Ok(Self::component(credentials))
    }

    pub fn component(credentials: Credentials) -> Self {
        let accepts = vec![Credentials {
            user: ORCHESTRATOR_USER.into(),
            password: credentials.password.clone(),
        }];
        Access::Authenticated(Authenticated {
            credentials,
            accepts,
            reserved_keys: None,
        })
    }
}

/// Put `access` into `config`. Returns the private folder holding the password dictionary,
/// which must live until the session is open (zenoh reads it then).
pub(crate) fn apply(
    config: &mut zenoh::Config,
    access: &Access,
) -> Result<Option<tempfile::TempDir>, String> {
    let Access::Authenticated(a) = access else {
        return Ok(None);
    };
    let json = |s: &str| serde_json::to_string(s).map_err(|e| e.to_string());
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value).map_err(|e| e.to_string())
    };
    set(
        config,
        "transport/auth/usrpwd/user",
        json(&a.credentials.user)?,
    )?;
    set(
        config,
        "transport/auth/usrpwd/password",
        json(&a.credentials.password)?,
    )?;
    let dir = write_dictionary(&a.accepts).map_err(|e| e.to_string())?;
    let path = dir.path().join("users");
    set(
        config,
        "transport/auth/usrpwd/dictionary_file",
        json(&path.display().to_string())?,
    )?;
    if let Some((run, roles)) = &a.reserved_keys {
        set(
            config,
            "access_control",
            access_control(run, roles).to_string(),
        )?;
    }
    Ok(Some(dir))
}

/// The dictionary `user:password`, one per line, as a 0600 file in a 0700 folder of its
/// own. (With credentials set and no dictionary entry, zenoh refuses every peer that
/// connects: an empty `accepts` is a session that accepts nobody.)
fn write_dictionary(accepts: &[Credentials]) -> Result<tempfile::TempDir, AuthError> {
    let mut builder = tempfile::Builder::new();
    builder.prefix("dam-bus-");
    // The folder private too (the umask would leave it 0755): nobody else lists it.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o700));
    }
    let dir = builder.tempdir().map_err(AuthError::Dictionary)?;
    let path = dir.path().join("users");
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut f = options.open(&path).map_err(AuthError::Dictionary)?;
    for c in accepts {
        check_password(&c.password)?;
        if !crate::keys::is_valid_chunk(&c.user) {
            return Err(AuthError::BadUser(c.user.clone()));
        }
        writeln!(f, "{}:{}", c.user, c.password).map_err(AuthError::Dictionary)?;
    }
    f.sync_all().map_err(AuthError::Dictionary)?;
    Ok(dir)
}

/// zenoh access control: everything is allowed but a role's own keys, which the other
/// roles' users may not declare a queryable or a liveliness token on, nor reply on.
fn access_control(run: &str, roles: &[String]) -> serde_json::Value {
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let mut guarded: Vec<&str> = roles.iter().map(String::as_str).collect();
    guarded.push(ORCHESTRATOR_USER);
    for (i, role) in guarded.iter().enumerate() {
        let others: Vec<&str> = roles
            .iter()
            .map(String::as_str)
            .filter(|r| r != role)
            .collect();
        if others.is_empty() {
            continue;
        }
        rules.push(serde_json::json!({
            "id": format!("keys_of_{i}"),
            "messages": ["declare_queryable", "reply", "liveliness_token"],
            "flows": ["ingress"],
            "permission": "deny",
            "key_exprs": [format!("dam/{run}/{role}/**")],
        }));
        subjects.push(serde_json::json!({
            "id": format!("not_{i}"),
            "usernames": others,
        }));
        policies.push(serde_json::json!({
            "id": format!("policy_{i}"),
            "rules": [format!("keys_of_{i}")],
            "subjects": [format!("not_{i}")],
        }));
    }
    serde_json::json!({
        "enabled": !rules.is_empty(),
        "default_permission": "allow",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passwords_are_long_random_and_hidden_from_debug() {
        let a = Credentials::generate("fluid");
        let b = Credentials::generate("fluid");
        assert_eq!(a.password.len(), 64);
        assert_ne!(a.password, b.password);
        assert!(!format!("{a:?}").contains(&a.password));
    }

    #[test]
    fn a_password_zenoh_would_misread_is_refused() {
        for bad in [
            "short",
            "has:a:colon-and-long-enough",
            "has a space in it, long",
        ] {
            assert!(Credentials::new("fluid", bad.into()).is_err(), "{bad}");
        }
        assert!(Credentials::new("flu/id", "x".repeat(20)).is_err());
        assert!(Credentials::new("fluid", "x".repeat(20)).is_ok());
    }

    #[cfg(unix)]
    #[test]
    fn the_dictionary_is_private() {
        use std::os::unix::fs::PermissionsExt;
        let fluid = Credentials::generate("fluid");
        let dir = write_dictionary(std::slice::from_ref(&fluid)).unwrap();
        let mode = |p: &std::path::Path| std::fs::metadata(p).unwrap().permissions().mode();
        assert_eq!(mode(dir.path()) & 0o777, 0o700);
        assert_eq!(mode(&dir.path().join("users")) & 0o777, 0o600);
        let text = std::fs::read_to_string(dir.path().join("users")).unwrap();
        assert_eq!(text, format!("fluid:{}\n", fluid.password));
    }
}
