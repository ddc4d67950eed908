//! The reduced `bench tradeoff` that CI runs: both models finish on the same race under the same
//! seeded conditions, their figures pass the bench's own consistency checks (bytes follow from
//! datagram counts, hashes were compared, an injected desync was repaired), and the structural
//! facts of the two designs hold.

use lockrace::tools::tradeoff::{bench_tradeoff, render_markdown, render_text, Condition, TradeoffConfig};

#[test]
fn both_models_finish_and_their_figures_are_consistent() {
    let lan = Condition::standard().remove(0);
    let lossy = Condition {
        name: "lossy".into(),
        latency_ms: 10,
        jitter_ms: 20,
        loss_pct: 5.0,
    };
    let config = TradeoffConfig {
        players: vec![2, 4],
        conditions: vec![lan.clone(), lossy],
        condition_players: 4,
        seconds: 4,
        seed: 11,
        link_kbps: None,
    };
    let mut seen = Vec::new();
    let report = bench_tradeoff(&config, |what| seen.push(what.to_string())).expect("the bench's checks");
    assert_eq!(report.rows.len(), 3, "2 and 4 players on the LAN, 4 on the lossy link");
    assert_eq!(seen.len(), 4, "progress for each run: {seen:?}");
    for row in &report.rows {
        let (l, c) = (&row.lockstep, &row.client_server);
        let what = format!("{} players, {}", row.players, row.condition.name);
        assert!(l.common.finished && l.agree, "{what}: lockstep did not finish equal");
        assert!(c.common.finished, "{what}: client/server did not finish");
        // The client/server host sends every client the whole world every tick.
        let expected = (row.players as f64 - 1.0) * 60.0;
        assert!(
            (c.common.host_packets_per_s - expected).abs() < 0.5,
            "{what}: {} states/s",
            c.common.host_packets_per_s
        );
        // A client sees nothing sooner than the 80 ms it draws in the past.
        assert!(
            c.common.input_latency.p50_ms >= 80.0,
            "{what}: {:?}",
            c.common.input_latency
        );
        assert!(c.common.drawn_error_m > 0.0, "{what}: drawing the past shows no lag");
        assert!(
            l.common.input_latency.samples > 100,
            "{what}: {:?}",
            l.common.input_latency
        );
        assert!(
            l.common.peer_up_bps < c.common.host_up_bps,
            "{what}: lockstep peer uploads more than a server"
        );
    }
    let lan_4 = report
        .rows
        .iter()
        .find(|r| r.players == 4 && r.condition == lan)
        .unwrap();
    assert!(
        lan_4.lockstep.common.input_latency.mean_ms < lan_4.client_server.common.input_latency.mean_ms,
        "on a LAN lockstep shows a control sooner"
    );
    let resync = report.resync.as_ref().expect("the resync run");
    assert!(resync.agree && resync.resyncs >= 1 && resync.bytes > 0, "{resync:?}");
    assert!(
        resync.detected_after_ticks <= 30,
        "found within one hash interval: {resync:?}"
    );
    let text = render_text(&report);
    assert!(
        text.contains("client/server") && text.contains("4 players, lossy"),
        "{text}"
    );
    let md = render_markdown(&report, "lockrace bench tradeoff");
    assert!(md.contains("| 4 | lan") || md.contains("| 4 | lan ("), "{md}");
}

#[test]
fn nonsense_parameters_are_refused_with_a_reason() {
    let config = TradeoffConfig {
        players: vec![40],
        seconds: 2,
        ..TradeoffConfig::default()
    };
    let err = bench_tradeoff(&config, |_| {}).unwrap_err().to_string();
    assert!(err.contains("players must be"), "{err}");
    let none = TradeoffConfig {
        conditions: Vec::new(),
        ..TradeoffConfig::default()
    };
    assert!(bench_tradeoff(&none, |_| {}).is_err());
}
