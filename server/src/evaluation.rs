//! The evaluation mode (`pmet serve --evaluate`): a server that fixes every setting, seed and
//! table of one evaluation, for agents in other processes, languages or machines.
//!
//! The evaluator's `pmet serve --evaluate` (Python) draws the trials (their seeds, agent seeds
//! and, on a suite split, private tables, from the evaluator's key) and hands them to this
//! server as an [`EvaluationPlan`]. Then:
//!
//! - a client creates an instance with `{"env_id": "PMETPush-v0"}` and is given the next trial:
//!   the server builds the instance itself, from the plan's settings and the trial's table and
//!   seed; env kwargs that differ from the plan's, and a seed, are refused (403);
//! - its resets take no seed and no options (403); the first starts the trial from its seed,
//!   each one an iteration, and after the plan's iterations the trial is over;
//! - each client's bearer token sees only the instances it created (403 on another's), and
//!   only the operator's token may shut the server down;
//! - the ground truth is withheld (no truth key in any reply, no privileged env, no
//!   rendering) and every create, reset and step goes to the truth log, with the instance's
//!   trial, seed and settings and each step's action, from which the evaluator's command
//!   rebuilds the results file with the code of `pmet eval`;
//! - when every trial's last iteration has ended, the server stops once every instance is
//!   closed, or [`CLOSE_GRACE`] later (a client's last close still gets its reply).

use crate::error::ServerError;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// How long the server waits, after every trial has ended, for the clients to close their
/// instances before it stops: 10 s, long enough for a client's last close round trip, short
/// enough that an evaluation's end is not held up by a client that never closes.
pub const CLOSE_GRACE: std::time::Duration = std::time::Duration::from_secs(10);

/// One trial of the plan: where it runs and its seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannedTrial {
    /// The trial's scenario: a name (a shipped scenario, `suite:SPLIT/INDEX`) or a whole
    /// scenario object (a private table).
    pub scenario: Value,
    /// The seed of the trial's first reset.
    pub seed: u64,
    /// The agent seed the client is given for its own draws.
    pub agent_seed: u64,
}

/// What the evaluator fixed: the settings, the trials and who may play them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationPlan {
    /// What the clients are told the scenario is: `peanut`, `suite:test` (never a table).
    pub scenario_name: String,
    /// The env kwargs of every instance (an object of `EnvKwargs` fields, without `scenario`).
    pub kwargs: serde_json::Map<String, Value>,
    /// The trials, in order: each instance created takes the next.
    pub trials: Vec<PlannedTrial>,
    /// Iterations per trial.
    pub iterations: u64,
    /// The clients' bearer tokens; each sees only its own instances.
    pub client_tokens: Vec<String>,
}

impl EvaluationPlan {
    /// The plan checked: trials, iterations and client tokens are given, tokens distinct and
    /// non-empty, and no kwarg names a scenario or the ground truth.
    pub fn check(&self, operator: Option<&str>) -> Result<(), ServerError> {
        let bad = |why: String| Err(ServerError::Config(format!("`evaluation`: {why}")));
        if self.trials.is_empty() || self.iterations == 0 {
            return bad("needs at least one trial of at least one iteration".into());
        }
        if self.client_tokens.is_empty() || self.client_tokens.iter().any(String::is_empty) {
            return bad("needs at least one client token, none empty".into());
        }
        let mut seen = std::collections::HashSet::new();
        for t in &self.client_tokens {
            if !seen.insert(t) || Some(t.as_str()) == operator {
                return bad(
                    "the client tokens must differ from each other and from the operator's".into(),
                );
            }
        }
        if operator.is_none_or(str::is_empty) {
            return bad("needs the operator's token (`token`), which shuts the server down".into());
        }
        for k in ["scenario", "privileged", "render_mode"] {
            if self.kwargs.contains_key(k) {
                return bad(format!("`kwargs` may not set `{k}`"));
            }
        }
        Ok(())
    }
}

/// Who sent a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Caller {
    /// No token is configured (an ordinary loopback server).
    Anyone,
    /// The operator's token.
    Operator,
    /// Client `k` of the plan's tokens.
    Client(usize),
}

/// The evaluation's running state.
pub struct Evaluation {
    /// The plan.
    pub plan: EvaluationPlan,
    next: Mutex<usize>,
    owners: Mutex<HashMap<String, usize>>,
    finished: AtomicUsize,
}

impl Evaluation {
    /// A fresh evaluation of `plan`.
    pub fn new(plan: EvaluationPlan) -> Evaluation {
        Evaluation {
            plan,
            next: Mutex::new(0),
            owners: Mutex::new(HashMap::new()),
            finished: AtomicUsize::new(0),
        }
    }

    /// The client whose token is `given`, if any.
    pub fn client_of(&self, given: &str) -> Option<usize> {
        use subtle::ConstantTimeEq;
        let digest = |s: &str| <sha2::Sha256 as sha2::Digest>::digest(s.as_bytes());
        self.plan
            .client_tokens
            .iter()
            .position(|t| bool::from(digest(given).as_slice().ct_eq(digest(t).as_slice())))
    }

    /// Hand out the next trial (its index), or refuse when every trial is handed out.
    pub fn take_trial(&self) -> Result<usize, ServerError> {
        let mut next = self.next.lock().unwrap_or_else(|p| p.into_inner());
        if *next >= self.plan.trials.len() {
            return Err(ServerError::Forbidden(format!(
                "every trial of this evaluation ({}) has been handed out",
                self.plan.trials.len()
            )));
        }
        *next += 1;
        Ok(*next - 1)
    }

    /// Record that `caller` owns instance `id`.
    pub fn own(&self, id: &str, caller: Caller) {
        if let Caller::Client(k) = caller {
            self.owners
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .insert(id.to_string(), k);
        }
    }

    /// Whether `caller` may use instance `id`: the operator any, a client its own.
    pub fn may_use(&self, id: &str, caller: Caller) -> bool {
        match caller {
            Caller::Operator => true,
            Caller::Anyone => false,
            Caller::Client(k) => {
                self.owners
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .get(id)
                    == Some(&k)
            }
        }
    }

    /// Count a trial whose last iteration ended; whether every trial now has.
    pub fn finish_trial(&self) -> bool {
        self.finished.fetch_add(1, Ordering::SeqCst) + 1 >= self.plan.trials.len()
    }

    /// Trials whose last iteration has ended.
    pub fn finished(&self) -> usize {
        self.finished.load(Ordering::SeqCst)
    }

    /// Whether every trial's last iteration has ended.
    pub fn all_finished(&self) -> bool {
        self.finished() >= self.plan.trials.len()
    }

    /// Refuse env kwargs of a create request that differ from the plan's (a client may repeat
    /// them, not change them): a 403 naming the first differing one.
    pub fn check_kwargs(&self, given: &Option<Value>) -> Result<(), ServerError> {
        let Some(Value::Object(given)) = given else {
            return match given {
                None | Some(Value::Null) => Ok(()),
                Some(v) => Err(ServerError::BadRequest(format!(
                    "invalid create body: field `kwargs`: {v} is not an object"
                ))),
            };
        };
        let defaults = serde_json::to_value(crate::instance::EnvKwargs::default())
            .map_err(|e| ServerError::Internal(format!("kwargs: {e}")))?;
        for (k, v) in given {
            let fixed = if k == "scenario" {
                Some(Value::String(self.plan.scenario_name.clone()))
            } else {
                self.plan
                    .kwargs
                    .get(k)
                    .cloned()
                    .or_else(|| defaults.get(k).cloned())
            };
            if fixed.as_ref() != Some(v) {
                return Err(ServerError::Forbidden(format!(
                    "env kwarg `{k}` = {v}: this evaluation fixes every setting ({k} = {}); send none",
                    fixed.map_or("not settable".to_string(), |f| f.to_string())
                )));
            }
        }
        Ok(())
    }
}
