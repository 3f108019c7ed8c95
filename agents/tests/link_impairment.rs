//! Impairment test of the acoustic channel engine: thousands of packets through Bernoulli loss,
//! Gilbert–Elliott bursts, a queue at half and at double its service rate, and an ALOHA medium, with the
//! measured counts, burst lengths and delays checked against closed-form statistics of the configured
//! model. Seeds are fixed and every bound is at least 5 standard deviations wide, so the test cannot flake;
//! each bound is also tight enough that a plausible wrong implementation (shared loss draws across
//! receivers, per-packet instead of per-second burst dynamics, no serialisation of the queue, no
//! collisions) fails it.

use auv_agents::link::rng::{Purpose, uniform};
use auv_agents::link::{AcousticChannel, Delivery, LinkProfile};
use auv_plant::VehicleId;
use std::collections::HashSet;

fn id(i: u16) -> VehicleId {
    VehicleId::new(i64::from(i)).unwrap()
}

fn team(n: u16) -> Vec<VehicleId> {
    (1..=n).map(id).collect()
}

fn profile(text: &str) -> LinkProfile {
    LinkProfile::from_toml_str(&format!("name = \"impairment\"\nmax_payload = 64\n{text}")).unwrap()
}

fn at_600_m(_: VehicleId, _: VehicleId, _: f64) -> f64 {
    600.0
}

/// Offers `n` packets from node 1, one every `period` seconds, and returns, per receiver, which arrived.
fn periodic(ch: &mut AcousticChannel, n: u64, period: f64, receivers: &[u16]) -> Vec<Vec<bool>> {
    let mut got = vec![vec![false; n as usize]; receivers.len()];
    let mut mark = |ds: Vec<Delivery>| {
        for d in ds {
            if let Some(r) = receivers.iter().position(|&r| id(r) == d.dst) {
                got[r][d.msg_id as usize] = true;
            }
        }
    };
    for k in 0..n {
        ch.offer(k as f64 * period, id(1), 16, k).unwrap();
        mark(ch.advance(k as f64 * period, at_600_m).unwrap());
    }
    mark(ch.drain(at_600_m).unwrap());
    got
}

/// Lengths of the runs of `value` in `xs`.
fn runs(xs: &[bool], value: bool) -> Vec<usize> {
    let mut out = Vec::new();
    let mut len = 0;
    for &x in xs {
        if x == value {
            len += 1;
        } else if len > 0 {
            out.push(len);
            len = 0;
        }
    }
    if len > 0 {
        out.push(len);
    }
    out
}

fn mean(xs: &[usize]) -> f64 {
    xs.iter().sum::<usize>() as f64 / xs.len() as f64
}

fn within(what: &str, measured: f64, expected: f64, sd: f64, k: f64) {
    eprintln!("{what}: measured {measured:.4}, expected {expected:.4}, {:.2} σ", (measured - expected) / sd);
    assert!(
        (measured - expected).abs() <= k * sd,
        "{what}: measured {measured}, expected {expected} ± {k}·{sd} ({:.1} σ off)",
        (measured - expected).abs() / sd
    );
}

#[test]
fn bernoulli_loss_is_independent_per_packet_and_per_receiver() {
    let p = 0.2;
    let n = 50_000u64;
    let mut ch = AcousticChannel::new(
        profile(&format!("airtime = {{ preamble_s = 0.5 }}\nloss = {{ bernoulli = {p} }}\n")),
        &team(3),
        11,
    )
    .unwrap();
    let got = periodic(&mut ch, n, 1.0, &[2, 3]);
    let nf = n as f64;
    for (r, g) in got.iter().enumerate() {
        let lost = g.iter().filter(|&&x| !x).count() as f64;
        within("lost packets", lost, nf * p, (nf * p * (1.0 - p)).sqrt(), 6.0);
        let s = ch.stats(id(1), id(r as u16 + 2)).unwrap();
        assert_eq!((s.offered, s.delivered + s.dropped.loss, s.dropped.total()), (n, n, s.dropped.loss));
        assert_eq!(s.delivered as f64, nf - lost);
        // Loss runs are geometric: mean 1/(1 − p), variance p/(1 − p)².
        let bursts = runs(g, false);
        let m = bursts.len() as f64;
        within("mean loss burst", mean(&bursts), 1.0 / (1.0 - p), p.sqrt() / (1.0 - p) / m.sqrt(), 6.0);
    }
    // Receivers decide independently: both lose a packet with probability p² (a shared draw would give p).
    let both = (0..n as usize).filter(|&k| !got[0][k] && !got[1][k]).count() as f64;
    within("lost at both receivers", both, nf * p * p, (nf * p * p * (1.0 - p * p)).sqrt(), 6.0);
}

/// The sampled continuous-time Gilbert–Elliott chain: with sojourn means T_G, T_B and packets Δ apart, the
/// state seen by successive packets is a Markov chain with P_BB = π_B + π_G·ρ and P_GG = π_G + π_B·ρ,
/// ρ = exp(−Δ (1/T_G + 1/T_B)).
struct SampledGe {
    pi_b: f64,
    rho: f64,
    p_bb: f64,
    p_gg: f64,
}

fn sampled(t_g: f64, t_b: f64, dt: f64) -> SampledGe {
    let pi_b = t_b / (t_g + t_b);
    let rho = (-dt * (1.0 / t_g + 1.0 / t_b)).exp();
    SampledGe { pi_b, rho, p_bb: pi_b + (1.0 - pi_b) * rho, p_gg: (1.0 - pi_b) + pi_b * rho }
}

#[test]
fn gilbert_elliott_bursts_have_the_configured_durations() {
    let (t_g, t_b, dt) = (20.0, 5.0, 1.0);
    let n = 100_000u64;
    let text = format!(
        "airtime = {{ preamble_s = 0.2 }}\nloss = {{ gilbert_elliott = {{ mean_good_s = {t_g}, mean_bad_s = {t_b}, loss_good = 0.0, loss_bad = 1.0 }} }}\n"
    );
    let mut ch = AcousticChannel::new(profile(&text), &team(2), 5).unwrap();
    let got = periodic(&mut ch, n, dt, &[2]).remove(0);
    let g = sampled(t_g, t_b, dt);
    let nf = n as f64;
    // Loss fraction π_B; the variance of a sum of a stationary two-state chain's indicators is inflated by
    // (1 + ρ)/(1 − ρ).
    let lost = got.iter().filter(|&&x| !x).count() as f64;
    let sd = (nf * g.pi_b * (1.0 - g.pi_b) * (1.0 + g.rho) / (1.0 - g.rho)).sqrt();
    within("lost packets", lost, nf * g.pi_b, sd, 6.0);
    assert_eq!(ch.stats(id(1), id(2)).unwrap().dropped.loss as f64, lost);
    // Bursts (runs of losses) are geometric with mean 1/(1 − P_BB) ≈ 5.65 packets; a per-packet chain with
    // P(bad → good) = Δ/T_B would give 5.0 (7.5 σ away), Bernoulli loss 1.25.
    let bursts = runs(&got, false);
    let sd = g.p_bb.sqrt() / (1.0 - g.p_bb) / (bursts.len() as f64).sqrt();
    within("mean burst length [packets]", mean(&bursts), 1.0 / (1.0 - g.p_bb), sd, 5.0);
    let gaps = runs(&got, true);
    let sd = g.p_gg.sqrt() / (1.0 - g.p_gg) / (gaps.len() as f64).sqrt();
    within("mean good run [packets]", mean(&gaps), 1.0 / (1.0 - g.p_gg), sd, 5.0);
    // Number of bursts ≈ N·π_B·(1 − P_BB).
    let expected = nf * g.pi_b * (1.0 - g.p_bb);
    within("number of bursts", bursts.len() as f64, expected, (expected * 4.0).sqrt(), 6.0);
}

#[test]
fn gilbert_elliott_with_bernoulli_combines_both_losses() {
    // Loss = 1 − (1 − p)(1 − (π_G e_G + π_B e_B)) for independent Bernoulli and GE draws.
    let (t_g, t_b, e_g, e_b, p) = (30.0, 10.0, 0.05, 0.6, 0.1);
    let n = 100_000u64;
    let text = format!(
        "airtime = {{ preamble_s = 0.2 }}\nloss = {{ bernoulli = {p}, gilbert_elliott = {{ mean_good_s = {t_g}, mean_bad_s = {t_b}, loss_good = {e_g}, loss_bad = {e_b} }} }}\n"
    );
    let mut ch = AcousticChannel::new(profile(&text), &team(2), 9).unwrap();
    let got = periodic(&mut ch, n, 1.0, &[2]).remove(0);
    let g = sampled(t_g, t_b, 1.0);
    let ge = (1.0 - g.pi_b) * e_g + g.pi_b * e_b;
    let q = 1.0 - (1.0 - p) * (1.0 - ge);
    let lost = got.iter().filter(|&&x| !x).count() as f64;
    // Burst correlation inflates the variance; (e_B − e_G)² π_B π_G (1 + ρ)/(1 − ρ) bounds the excess.
    let var =
        n as f64 * (q * (1.0 - q) + (e_b - e_g).powi(2) * g.pi_b * (1.0 - g.pi_b) * (1.0 + g.rho) / (1.0 - g.rho));
    within("lost packets", lost, n as f64 * q, var.sqrt(), 6.0);
}

#[test]
fn queueing_delay_matches_m_d_1_and_overload_is_dropped_at_the_queue() {
    // EvoLogics-like airtime for 32 B: D = 0.15 + 256/720 s; Poisson offers at ρ = 0.5; 600 m → 0.4 s.
    let evo = "airtime = { preamble_s = 0.15, bitrate_bps = 720.0 }\nprocessing_s = 0.05\npropagation = { model = \"distance\" }\n";
    let mut ch = AcousticChannel::new(profile(evo), &team(2), 3).unwrap();
    let d = 0.15 + 256.0 / 720.0;
    let rho = 0.5;
    let lambda = rho / d;
    let n = 40_000u64;
    let mut t = 0.0;
    let mut delays = Vec::new();
    for k in 0..n {
        t += -(1.0 - uniform(42, Purpose::Bernoulli, 0, 0, k)).ln() / lambda;
        ch.offer(t, id(1), 32, k).unwrap();
        delays.extend(ch.advance(t, at_600_m).unwrap().iter().map(|x| x.arrival - x.sent));
    }
    delays.extend(ch.drain(at_600_m).unwrap().iter().map(|x| x.arrival - x.sent));
    assert_eq!(delays.len() as u64, n);
    let fixed = d + 600.0 / 1500.0 + 0.05;
    let min = delays.iter().copied().fold(f64::INFINITY, f64::min);
    assert!((min - fixed).abs() < 1e-9, "the fastest packet waits for nothing: {min} vs {fixed}");
    // Pollaczek–Khinchine for deterministic service: W_q = ρ D / (2 (1 − ρ)) = 0.253 s (sd of the estimate
    // ≈ 0.005 s at this length; no queueing would give 0).
    let wq = rho * d / (2.0 * (1.0 - rho));
    let s = ch.stats(id(1), id(2)).unwrap();
    let mean_delay = s.mean_delay_s().unwrap();
    assert!((mean_delay - delays.iter().sum::<f64>() / n as f64).abs() < 1e-9);
    within("mean queueing delay [s]", mean_delay - fixed, wq, 0.005, 5.0);
    assert!(s.max_delay_s > mean_delay + wq);

    // Twice the service rate into a queue of 4 (drop-oldest): the modem sends one packet per D, the rest is
    // dropped at the queue, and what is delivered is never more than 5 service times old.
    let overload = format!("{evo}queue = {{ capacity = 4, policy = \"drop-oldest\" }}\n");
    let mut ch = AcousticChannel::new(profile(&overload), &team(2), 3).unwrap();
    let n = 20_000u64;
    for k in 0..n {
        ch.offer(k as f64 * d / 2.0, id(1), 32, k).unwrap();
    }
    ch.drain(at_600_m).unwrap();
    let s = ch.stats(id(1), id(2)).unwrap();
    assert!((s.delivered as i64 - (n / 2) as i64).abs() <= 5, "{s:?}");
    assert_eq!(s.delivered + s.dropped.queue_full, n);
    assert!(s.max_delay_s <= fixed + 5.0 * d + 1e-9, "{}", s.max_delay_s);
}

#[test]
fn aloha_collisions_follow_the_vulnerable_window() {
    // n nodes, Poisson offers of rate λ each, airtime D, no propagation, half-duplex and destructive
    // collisions: a packet reaches a given receiver iff none of the other n − 1 modems (the n − 2 other
    // senders and the receiver itself) starts within ±D of it: P = exp(−2 (n − 1) λ D). The light load keeps
    // queueing (which would thin the process) negligible.
    let (nodes, g, d) = (5u16, 0.02, 1.0);
    let text = format!(
        "airtime = {{ preamble_s = {d} }}\npropagation = {{ model = \"fixed\", delay_s = 0.0 }}\nhalf_duplex = true\ncollisions = \"destructive\"\n"
    );
    let mut ch = AcousticChannel::new(profile(&text), &team(nodes), 2).unwrap();
    let per_node = 20_000u64;
    let lambda = g / d;
    let mut offers = Vec::new();
    for s in 1..=nodes {
        let mut t = 0.0;
        for k in 0..per_node {
            t += -(1.0 - uniform(77, Purpose::Bernoulli, s, 0, k)).ln() / lambda;
            offers.push((t, s, k));
        }
    }
    offers.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut delivered = HashSet::new();
    for &(t, s, k) in &offers {
        ch.offer(t, id(s), 8, u64::from(s) << 32 | k).unwrap();
        delivered.extend(ch.advance(t, at_600_m).unwrap().iter().map(|x| (x.src, x.dst, x.msg_id)));
    }
    delivered.extend(ch.drain(at_600_m).unwrap().iter().map(|x| (x.src, x.dst, x.msg_id)));
    let tot = ch.totals();
    let trials = (per_node * u64::from(nodes) * u64::from(nodes - 1)) as f64;
    assert_eq!(tot.offered as f64, trials);
    assert_eq!(tot.delivered as usize, delivered.len());
    assert_eq!(tot.delivered + tot.dropped.collision + tot.dropped.half_duplex, tot.offered);
    let p = (-2.0 * f64::from(nodes - 1) * lambda * d).exp();
    // Outcomes of one packet at the n − 1 receivers are correlated (one interferer can hit all of them):
    // bound the variance by treating each packet's n − 1 outcomes as one.
    let sd = (trials * f64::from(nodes - 1) * p * (1.0 - p)).sqrt();
    within("delivered (ALOHA)", tot.delivered as f64, trials * p, sd, 6.0);
    // Four other modems can collide with a packet, only the receiver itself makes it half-duplex.
    assert!(tot.dropped.collision > tot.dropped.half_duplex);
}
