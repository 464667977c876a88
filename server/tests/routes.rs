//! Router tests without a socket: the protocol, errors as JSON, auth and limits.

use axum::body::Body;
use axum::http::{Request, StatusCode};
use http_body_util::BodyExt;
use pmet_server::{router, AppState, ServerConfig};
use serde_json::{json, Value};
use std::sync::Arc;
use tower::ServiceExt;

async fn call(
    app: &axum::Router,
    method: &str,
    uri: &str,
    body: &str,
    token: Option<&str>,
) -> (StatusCode, Value) {
    let mut req = Request::builder()
        .method(method)
        .uri(uri)
        .header("content-type", "application/json");
    if let Some(t) = token {
        req = req.header("authorization", format!("Bearer {t}"));
    }
    let r = app
        .clone()
        .oneshot(req.body(Body::from(body.to_string())).unwrap())
        .await
        .unwrap();
    let status = r.status();
    let bytes = r.into_body().collect().await.unwrap().to_bytes();
    let v = if bytes.is_empty() {
        Value::Null
    } else {
        serde_json::from_slice(&bytes).unwrap()
    };
    (status, v)
}

fn app(cfg: ServerConfig) -> axum::Router {
    router(Arc::new(AppState::new(cfg).unwrap()))
}

#[tokio::test]
async fn create_reset_step_close() {
    let app = app(ServerConfig::default());
    let (s, v) = call(
        &app,
        "POST",
        "/v1/envs/",
        r#"{"env_id": "PMETPush-v0", "seed": 1}"#,
        None,
    )
    .await;
    assert_eq!(s, StatusCode::OK, "{v}");
    let id = v["instance_id"].as_str().unwrap().to_string();
    let (s, v) = call(&app, "GET", "/v1/envs/", "", None).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(v["all_envs"][&id], "PMETPush-v0");
    // stepping before the reset is a client fault
    let (s, v) = call(
        &app,
        "POST",
        &format!("/v1/envs/{id}/step/"),
        r#"{"action": [0, 0]}"#,
        None,
    )
    .await;
    assert_eq!(s, StatusCode::BAD_REQUEST, "{v}");
    assert!(v["message"].as_str().unwrap().contains("reset"));
    let (s, v) = call(&app, "POST", &format!("/v1/envs/{id}/reset/"), "null", None).await;
    assert_eq!(s, StatusCode::OK, "{v}");
    assert_eq!(v["observation"].as_array().unwrap().len(), 12);
    assert_eq!(v["info"]["trial"], 1);
    let (s, v) = call(
        &app,
        "POST",
        &format!("/v1/envs/{id}/step/"),
        r#"{"action": [0.2, -0.5]}"#,
        None,
    )
    .await;
    assert_eq!(s, StatusCode::OK, "{v}");
    assert_eq!(
        v["done"],
        json!(v["terminated"].as_bool().unwrap() || v["truncated"].as_bool().unwrap())
    );
    assert_eq!(v["reward"], 0.0); // reward version 2: a push that neither succeeds nor fails
    let (s, _) = call(&app, "POST", &format!("/v1/envs/{id}/close/"), "", None).await;
    assert_eq!(s, StatusCode::NO_CONTENT);
    let (s, v) = call(&app, "POST", &format!("/v1/envs/{id}/reset/"), "", None).await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    assert!(v["message"].as_str().unwrap().contains(&id));
}

#[tokio::test]
async fn client_faults_are_json_4xx() {
    let app = app(ServerConfig {
        body_limit_bytes: 256,
        ..ServerConfig::default()
    });
    for (body, needle) in [
        (r#"{"env_id": "PMETPush-v0""#, "malformed JSON"),
        (r#"{"env_id": 3}"#, "env_id"),
        (r#"{"env_id": "CartPole-v1"}"#, "CartPole-v1"),
        (
            r#"{"env_id": "PMETPush-v0", "kwargs": {"obs_mode": "pixels"}}"#,
            "obs_mode",
        ),
        (
            r#"{"env_id": "PMETPush-v0", "kwargs": {"scenario": "/etc/passwd"}}"#,
            "not a shipped scenario",
        ),
        (r#"{"env_id": "PMETPush-v0", "colour": 1}"#, "colour"),
    ] {
        let (s, v) = call(&app, "POST", "/v1/envs/", body, None).await;
        assert_eq!(s, StatusCode::BAD_REQUEST, "{body}: {v}");
        let m = v["message"].as_str().unwrap();
        assert!(m.contains(needle), "{body}: {m}");
    }
    let big = format!(r#"{{"env_id": "{}"}}"#, "x".repeat(1000));
    let (s, v) = call(&app, "POST", "/v1/envs/", &big, None).await;
    assert_eq!(s, StatusCode::PAYLOAD_TOO_LARGE);
    assert!(v["message"].is_string());
    let (s, v) = call(&app, "GET", "/v1/envs/abc/step/", "", None).await;
    assert_eq!(s, StatusCode::METHOD_NOT_ALLOWED);
    assert!(v["message"].as_str().unwrap().contains("GET"));
    let (s, v) = call(&app, "GET", "/nowhere", "", None).await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    assert!(v["message"].as_str().unwrap().contains("/nowhere"));
}

#[tokio::test]
async fn a_bad_seed_is_the_python_envs_invalid_argument() {
    let app = app(ServerConfig::default());
    for seed in ["-1", "9223372036854775808", "1.5", "\"7\""] {
        let body = format!(r#"{{"env_id": "PMETPush-v0", "seed": {seed}}}"#);
        let (s, v) = call(&app, "POST", "/v1/envs/", &body, None).await;
        assert_eq!(s, StatusCode::BAD_REQUEST, "{seed}: {v}");
        assert_eq!(v["kind"], "invalid_argument", "{seed}: {v}");
        assert_eq!(
            v["message"],
            format!("invalid argument `seed` = {seed}: must be an int in [0, 2**63)")
        );
    }
    let (_, v) = call(
        &app,
        "POST",
        "/v1/envs/",
        r#"{"env_id": "PMETPush-v0"}"#,
        None,
    )
    .await;
    let id = v["instance_id"].as_str().unwrap().to_string();
    let (s, v) = call(
        &app,
        "POST",
        &format!("/v1/envs/{id}/reset/"),
        r#"{"seed": -1}"#,
        None,
    )
    .await;
    assert_eq!(s, StatusCode::BAD_REQUEST, "{v}");
    assert_eq!(
        v["message"],
        "invalid argument `seed` = -1: must be an int in [0, 2**63)"
    );
    // the largest seed is taken
    let body = r#"{"seed": 9223372036854775807}"#;
    let (s, v) = call(&app, "POST", &format!("/v1/envs/{id}/reset/"), body, None).await;
    assert_eq!(s, StatusCode::OK, "{v}");
}

#[tokio::test]
async fn token_and_instance_limit() {
    let app = app(ServerConfig {
        token: Some("s3cret".into()),
        max_envs: 2,
        ..ServerConfig::default()
    });
    let create = r#"{"env_id": "PMETPush-v0"}"#;
    for t in [None, Some("wrong"), Some("s3cre"), Some("s3cret0")] {
        let (s, v) = call(&app, "POST", "/v1/envs/", create, t).await;
        assert_eq!(s, StatusCode::UNAUTHORIZED, "{t:?}: {v}");
    }
    for _ in 0..2 {
        let (s, _) = call(&app, "POST", "/v1/envs/", create, Some("s3cret")).await;
        assert_eq!(s, StatusCode::OK);
    }
    let (s, v) = call(&app, "POST", "/v1/envs/", create, Some("s3cret")).await;
    assert_eq!(s, StatusCode::TOO_MANY_REQUESTS);
    assert!(v["message"].as_str().unwrap().contains("limit"));
}

#[test]
fn non_loopback_bind_needs_a_token() {
    let cfg = ServerConfig {
        host: "0.0.0.0".into(),
        ..ServerConfig::default()
    };
    let e = cfg.bind_ip().unwrap_err().to_string();
    assert!(e.contains("token"), "{e}");
    let ok = ServerConfig {
        host: "0.0.0.0".into(),
        token: Some("t".into()),
        ..ServerConfig::default()
    };
    assert!(ok.bind_ip().is_ok());
    assert!(ServerConfig::default().bind_ip().unwrap().is_loopback());
    let bad = ServerConfig {
        request_timeout_s: 0.0,
        ..ServerConfig::default()
    };
    assert!(bad
        .bind_ip()
        .unwrap_err()
        .to_string()
        .contains("request_timeout_s"));
}

/// Create an instance from a create body, reset it, take one step of `action`: (instance id,
/// the reset's reply, the step's reply).
async fn create_reset_step(app: &axum::Router, body: &str, action: &str) -> (String, Value, Value) {
    let (s, v) = call(app, "POST", "/v1/envs/", body, None).await;
    assert_eq!(s, StatusCode::OK, "{v}");
    let id = v["instance_id"].as_str().unwrap().to_string();
    let (s, r) = call(app, "POST", &format!("/v1/envs/{id}/reset/"), "", None).await;
    assert_eq!(s, StatusCode::OK, "{r}");
    let step = format!(r#"{{"action": {action}}}"#);
    let (s, st) = call(app, "POST", &format!("/v1/envs/{id}/step/"), &step, None).await;
    assert_eq!(s, StatusCode::OK, "{st}");
    (id, r, st)
}

#[tokio::test]
async fn withhold_truth_keeps_the_truth_in_the_servers_record() {
    let log = std::env::temp_dir().join(format!("pmet-truth-test-{}.jsonl", std::process::id()));
    let _ = std::fs::remove_file(&log);
    let app = app(ServerConfig {
        withhold_truth: true,
        truth_log: log.to_string_lossy().into_owned(),
        ..ServerConfig::default()
    });
    // a privileged observation is ground truth: refused
    let (s, v) = call(
        &app,
        "POST",
        "/v1/envs/",
        r#"{"env_id": "PMETPush-v0", "kwargs": {"privileged": true}}"#,
        None,
    )
    .await;
    assert_eq!(s, StatusCode::FORBIDDEN, "{v}");
    assert_eq!(v["kind"], "truth_withheld");
    let (id, r, st) = create_reset_step(
        &app,
        r#"{"env_id": "PMETPush-v0", "seed": 2}"#,
        "[0.0, 0.0]",
    )
    .await;
    for info in [&r["info"], &st["info"]] {
        for k in pmet_env::task::GROUND_TRUTH_KEYS {
            assert!(info.get(k).is_none(), "{k} in a reply");
        }
        assert!(info.get("estimated_pose").is_some());
    }
    let (s, v) = call(&app, "GET", &format!("/v1/envs/{id}/render/"), "", None).await;
    assert_eq!(s, StatusCode::FORBIDDEN, "{v}");
    let lines: Vec<Value> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["event"], "reset");
    assert_eq!(lines[1]["event"], "step");
    for l in &lines {
        assert_eq!(l["instance_id"], id);
        for k in pmet_env::task::GROUND_TRUTH_KEYS {
            assert!(l.get(k).is_some(), "{k} missing from the record");
        }
    }
    let _ = std::fs::remove_file(&log);
}

#[tokio::test]
async fn a_missing_budget_is_refused_and_the_task_truncates() {
    let app = app(ServerConfig::default());
    let (s, v) = call(
        &app,
        "POST",
        "/v1/envs/",
        r#"{"env_id": "PMETPush-v0", "kwargs": {"max_episode_steps": null}}"#,
        None,
    )
    .await;
    assert_eq!(s, StatusCode::BAD_REQUEST, "{v}");
    assert!(v["message"].as_str().unwrap().contains("max_episode_steps"));
    let body = r#"{"env_id": "PMETPush-v0", "seed": 4, "kwargs": {"max_episode_steps": 1}}"#;
    let (_, _, st) = create_reset_step(&app, body, "[0.0, -1.0]").await;
    assert!(st["truncated"].as_bool().unwrap() || st["terminated"].as_bool().unwrap());
}

/// An evaluation server of 2 trials × 1 iteration of 3 pushes on peanut, two clients.
fn evaluation(log: &std::path::Path) -> axum::Router {
    let plan = json!({
        "scenario_name": "peanut",
        "kwargs": {"max_episode_steps": 3},
        "trials": [
            {"scenario": "peanut", "seed": 11, "agent_seed": 101},
            {"scenario": "peanut", "seed": 12, "agent_seed": 102},
        ],
        "iterations": 1,
        "client_tokens": ["alice", "bob"],
    });
    let cfg = ServerConfig {
        token: Some("operator".into()),
        truth_log: log.to_string_lossy().into_owned(),
        evaluation: Some(serde_json::from_value(plan).unwrap()),
        ..ServerConfig::default()
    };
    app(cfg)
}

/// Client `alice` (instance `ia`) lists only her own instance and is refused every route of
/// bob's (`ib`).
async fn assert_each_client_sees_only_its_own(app: &axum::Router, ia: &str, ib: &str) {
    let (_, v) = call(app, "GET", "/v1/envs/", "", Some("alice")).await;
    assert_eq!(v["all_envs"].as_object().unwrap().len(), 1);
    assert!(v["all_envs"].get(ia).is_some());
    for (m, route) in [
        ("POST", "reset/"),
        ("POST", "close/"),
        ("GET", "action_space/"),
    ] {
        let (s, _) = call(app, m, &format!("/v1/envs/{ib}/{route}"), "", Some("alice")).await;
        assert_eq!(s, StatusCode::FORBIDDEN, "{route}");
    }
}

/// The truth log of the evaluation server holds, for instance `ia`: its creation with its seed
/// and settings, the reset with the truth, then the steps' actions.
fn assert_truth_log(log: &std::path::Path, ia: &str) {
    let lines: Vec<Value> = std::fs::read_to_string(log)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let mine: Vec<&Value> = lines.iter().filter(|l| l["instance_id"] == ia).collect();
    assert_eq!(mine[0]["event"], "create");
    assert_eq!(mine[0]["seed"], 11);
    assert_eq!(mine[0]["settings"]["max_episode_steps"], 3);
    assert_eq!(mine[1]["event"], "reset");
    assert!(mine[1].get("true_max_error").is_some());
    assert_eq!(mine[2]["action"], json!([0.0, -1.0]));
}

/// The evaluation mode fixes the settings and the seeds, keeps each client to its own
/// instances and the shutdown to the operator, withholds the truth and logs it with each
/// instance's seed and settings and each step's action.
#[tokio::test]
async fn an_evaluation_server_fixes_every_setting_and_seed() {
    let dir = std::env::temp_dir().join(format!("pmet-eval-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("truth.jsonl");
    let app = evaluation(&log);
    let create = |body: &'static str, token: &'static str| {
        let app = app.clone();
        async move { call(&app, "POST", "/v1/envs/", body, Some(token)).await }
    };
    // a setting, a seed, a privileged env: refused, naming what the evaluation fixes
    for body in [
        r#"{"env_id": "PMETPush-v0", "kwargs": {"success_tolerance": 0.05}}"#,
        r#"{"env_id": "PMETPush-v0", "seed": 3}"#,
        r#"{"env_id": "PMETPush-v0", "kwargs": {"privileged": true}}"#,
        r#"{"env_id": "PMETPush-v0", "kwargs": {"scenario": "kidney"}}"#,
    ] {
        let (s, v) = create(body, "alice").await;
        assert_eq!(s, StatusCode::FORBIDDEN, "{body}: {v}");
        assert_eq!(v["kind"], "forbidden");
    }
    // repeating a fixed setting is fine; the reply names the trial and the agent seed
    let (s, a) = create(
        r#"{"env_id": "PMETPush-v0", "kwargs": {"max_episode_steps": 3, "scenario": "peanut"}}"#,
        "alice",
    )
    .await;
    assert_eq!(s, StatusCode::OK, "{a}");
    assert_eq!(
        (a["trial"].as_u64(), a["agent_seed"].as_u64()),
        (Some(1), Some(101))
    );
    let (_, b) = create(r#"{"env_id": "PMETPush-v0"}"#, "bob").await;
    assert_eq!(b["trial"], 2);
    let (s, _) = create(r#"{"env_id": "PMETPush-v0"}"#, "bob").await;
    assert_eq!(s, StatusCode::FORBIDDEN); // every trial handed out
    let (ia, ib) = (
        a["instance_id"].as_str().unwrap(),
        b["instance_id"].as_str().unwrap(),
    );
    assert_each_client_sees_only_its_own(&app, ia, ib).await;
    // a reset takes no seed and no options
    let (s, _) = call(
        &app,
        "POST",
        &format!("/v1/envs/{ia}/reset/"),
        r#"{"seed": 5}"#,
        Some("alice"),
    )
    .await;
    assert_eq!(s, StatusCode::FORBIDDEN);
    let (s, r) = call(
        &app,
        "POST",
        &format!("/v1/envs/{ia}/reset/"),
        "",
        Some("alice"),
    )
    .await;
    assert_eq!(s, StatusCode::OK, "{r}");
    assert!(r["info"].get("true_max_error").is_none() && r["info"].get("is_success").is_none());
    for _ in 0..3 {
        let (s, r) = call(
            &app,
            "POST",
            &format!("/v1/envs/{ia}/step/"),
            r#"{"action": [0.0, -1.0]}"#,
            Some("alice"),
        )
        .await;
        assert_eq!(s, StatusCode::OK, "{r}");
        if r["done"].as_bool().unwrap() {
            break;
        }
    }
    // the trial's one iteration is done: no further reset
    let (s, _) = call(
        &app,
        "POST",
        &format!("/v1/envs/{ia}/reset/"),
        "",
        Some("alice"),
    )
    .await;
    assert_eq!(s, StatusCode::FORBIDDEN);
    // only the operator shuts it down
    let (s, _) = call(&app, "POST", "/v1/shutdown/", "", Some("alice")).await;
    assert_eq!(s, StatusCode::FORBIDDEN);
    let (s, _) = call(&app, "POST", "/v1/shutdown/", "", Some("operator")).await;
    assert_eq!(s, StatusCode::OK);
    let (s, _) = call(&app, "GET", "/v1/envs/", "", Some("mallory")).await;
    assert_eq!(s, StatusCode::UNAUTHORIZED);
    assert_truth_log(&log, ia);
    std::fs::remove_dir_all(&dir).ok();
}
