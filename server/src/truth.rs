//! The server-side record of the ground truth that `withhold_truth` keeps out of the replies:
//! one JSON line per reset and step of every instance, for whoever runs the server to score
//! remote agents with.

use crate::error::ServerError;
use serde_json::{Map, Value};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::sync::Mutex;

/// An append-only JSON-lines file of withheld truth. Each line is an object with the
/// instance id, the event (`reset` or `step`), the trial, iteration and pushes, how a step
/// ended (`terminated`, `truncated`, `failure`), and the ground-truth keys
/// ([`pmet_env::task::GROUND_TRUTH_KEYS`]) as the info had them.
pub struct TruthLog {
    path: String,
    out: Mutex<BufWriter<File>>,
}

impl TruthLog {
    /// Open (create or append to) the record at `path`.
    pub fn open(path: &str) -> Result<TruthLog, ServerError> {
        let f = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| {
                ServerError::Config(format!("`truth_log` = {path:?}: cannot open it: {e}"))
            })?;
        Ok(TruthLog {
            path: path.to_string(),
            out: Mutex::new(BufWriter::new(f)),
        })
    }

    /// Where the record is written.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Append one line and flush it, so that a record is complete whenever the server stops.
    pub fn append(&self, line: &Value) -> Result<(), ServerError> {
        let mut out = self.out.lock().unwrap_or_else(|p| p.into_inner());
        serde_json::to_writer(&mut *out, line)
            .map_err(|e| ServerError::Internal(format!("truth record: {e}")))?;
        out.write_all(b"\n")?;
        out.flush()?;
        Ok(())
    }
}

/// Move the ground-truth keys out of `info` (a JSON object) into a new object.
pub fn take_truth(info: &mut Value) -> Map<String, Value> {
    let mut truth = Map::new();
    if let Some(obj) = info.as_object_mut() {
        for k in pmet_env::task::GROUND_TRUTH_KEYS {
            if let Some(v) = obj.remove(k) {
                truth.insert(k.to_string(), v);
            }
        }
    }
    truth
}
