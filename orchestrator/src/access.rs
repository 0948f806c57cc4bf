//! The credentials of one run (schemas/WIRE.md, "Security"): a fresh password for each
//! role it starts, the run's password from the environment for each role it attaches to,
//! and the orchestrator's session, which accepts exactly those and keeps each role's keys
//! to that role.

use schemas::auth::{Access, Authenticated, Credentials, ORCHESTRATOR_USER, PASSWORD_ENV};
use std::collections::BTreeMap;

pub struct RunAccess {
    run_id: String,
    roles: BTreeMap<String, Credentials>,
    orchestrator: Credentials,
}

impl RunAccess {
    /// `started`: roles whose process the orchestrator starts (each gets a password of its
    /// own); `attached`: roles already on the bus, started by the user with the run's
    /// password in their environment, which the orchestrator then needs in its own.
    pub fn new(run_id: &str, started: &[&str], attached: &[&str]) -> Result<Self, String> {
        let shared = if attached.is_empty() {
            None
        } else {
            let c = Credentials::from_env(ORCHESTRATOR_USER).map_err(|e| {
                format!(
                    "attaching to {} needs the password the component was started with, in {PASSWORD_ENV}: {e}",
                    attached.join(", ")
                )
            })?;
            Some(c.password)
        };
        let mut roles = BTreeMap::new();
        for r in started {
            roles.insert(r.to_string(), Credentials::generate(r));
        }
        for r in attached {
            let password = shared.clone().unwrap_or_default();
            roles.insert(
                r.to_string(),
                Credentials {
                    user: r.to_string(),
                    password,
                },
            );
        }
        let orchestrator = match shared {
            Some(password) => Credentials {
                user: ORCHESTRATOR_USER.into(),
                password,
            },
            None => Credentials::generate(ORCHESTRATOR_USER),
        };
        Ok(RunAccess {
            run_id: run_id.to_string(),
            roles,
            orchestrator,
        })
    }

    /// The password a started role's process gets in [`PASSWORD_ENV`].
    pub fn password(&self, role: &str) -> Option<&str> {
        self.roles.get(role).map(|c| c.password.as_str())
    }

    /// The orchestrator's session: it accepts the run's roles, each with its password, and
    /// denies each role's keys to the others.
    pub fn session_access(&self) -> Access {
        Access::Authenticated(Authenticated {
            credentials: self.orchestrator.clone(),
            accepts: self.roles.values().cloned().collect(),
            reserved_keys: Some((self.run_id.clone(), self.roles.keys().cloned().collect())),
        })
    }
}
