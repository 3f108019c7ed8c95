use super::*;
use auv_plant::disturbance::{GaussianStream, Stream};

/// A yaw-only regression y = φ Γ + e (the other columns zero, their commands below the excitation floor).
fn yaw_regression(phi: f64, gamma: f64, e: f64) -> Regression {
    let mut h = H35::zeros();
    h[(2, 2)] = phi;
    Regression { y: Vector3::new(0.0, 0.0, phi * gamma + e), h, tau: Input::new(0.0, 0.0, 50.0) }
}

fn estimator(mu: f64) -> LoeEstimator {
    let cfg = EstimatorConfig { forgetting: mu, estimate_current: false, ..EstimatorConfig::default() };
    LoeEstimator::new(cfg, VehicleParams::default(), 0.2)
}

/// (E.3): in steady state std(Γ̂) = (σ_e/|φ|)·√((1 − μ)/(1 + μ)). Samples 400 steps apart (μ⁴⁰⁰ ≈ 0: they are
/// independent), N = 20 000: the sample std's relative std is 1/√(2N) = 0.5 %, the bound is 5σ = 2.5 %; the
/// sample mean is within 5 standard errors of Γ.
#[test]
fn steady_state_std_matches_the_closed_form() {
    for (mu, phi, sigma, gamma) in [(0.9, 0.1, 2e-3, 0.8), (0.97, 0.05, 1e-3, 0.6)] {
        let mut est = estimator(mu);
        let mut noise = GaussianStream::new(7, 0, Stream::Measurement);
        for _ in 0..400 {
            est.update(&yaw_regression(phi, gamma, sigma * noise.sample()));
        }
        let n = 20_000;
        let mut xs = Vec::with_capacity(n);
        for _ in 0..n {
            for _ in 0..400 {
                est.update(&yaw_regression(phi, gamma, sigma * noise.sample()));
            }
            xs.push(est.gamma_raw()[2]);
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let std = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let want = sigma / phi * ((1.0 - mu) / (1.0 + mu)).sqrt();
        assert!((std / want - 1.0).abs() < 5.0 / (2.0 * n as f64).sqrt(), "μ = {mu}: std {std} vs {want}");
        assert!((mean - gamma).abs() < 5.0 * want / (n as f64).sqrt(), "μ = {mu}: mean {mean}");
        assert_eq!(est.gamma_raw()[..2], [1.0, 1.0], "frozen axes untouched");
    }
}

/// A step of Γ from 1 to 0.6: once P has settled, Γ̂ − Γ decays exactly as μⁿ (the exponentially weighted
/// mean of a constant regressor), so after n = 1/(1 − μ) steps — the time constant T_s/(1 − μ) — a fraction
/// μ^{1/(1−μ)} ≈ e⁻¹ of the step is left. A ramp of ρ per step is followed with the lag ρ μ/(1 − μ).
#[test]
fn step_and_ramp_follow_the_time_constant() {
    let mu = 0.9;
    let mut est = estimator(mu);
    for _ in 0..500 {
        est.update(&yaw_regression(0.2, 1.0, 0.0));
    }
    assert!((est.gamma_raw()[2] - 1.0).abs() < 1e-12);
    let n_tau = (1.0 / (1.0 - mu)).round() as i32;
    for n in 1..=60 {
        est.update(&yaw_regression(0.2, 0.6, 0.0));
        let left = (est.gamma_raw()[2] - 0.6) / 0.4;
        assert!((left - mu.powi(n)).abs() < 1e-9, "step {n}: {left} vs μⁿ = {}", mu.powi(n));
        if n == n_tau {
            assert!((left - (-1.0f64).exp()).abs() < 0.03, "one time constant: {left}");
        }
    }
    assert!((est.config().time_constant(0.2) - 2.0).abs() < 1e-12);
    // Ramp down by ρ per step from 1 (stays inside [Γ_min, 1]).
    let mut est = estimator(mu);
    for _ in 0..500 {
        est.update(&yaw_regression(0.2, 1.0, 0.0));
    }
    let rho = 1e-3;
    let mut g = 1.0;
    for _ in 0..300 {
        g -= rho;
        est.update(&yaw_regression(0.2, g, 0.0));
    }
    let lag = est.gamma_raw()[2] - g;
    assert!((lag - rho * mu / (1.0 - mu)).abs() < 1e-9, "ramp lag {lag}");
}

/// A vehicle at cruise with the thesis's current and noise, its yaw and sway commands below the excitation
/// floor: those axes are frozen, their Γ̂ and covariance stay exactly as they were; a zero surge command
/// freezes surge too.
#[test]
fn zero_command_freezes_the_axis() {
    let p = VehicleParams::default();
    let mut est = LoeEstimator::new(EstimatorConfig::default(), p.clone(), 0.2);
    let mut sim =
        auv_plant::TeamSim::new(auv_plant::PlantConfig::thesis(3), vec![State::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0)])
            .unwrap();
    let p0 = est.covariance_diagonal();
    for k in 0..300u64 {
        let tau = if k < 150 { Input::new(170.0, 2.0, -1.0) } else { Input::zeros() };
        est.measured(k, &sim.measurements()[0].state);
        est.commanded(k, &tau);
        sim.step(&[tau]).unwrap();
        if k > 0 {
            assert_eq!(est.gamma_raw()[1..], [1.0, 1.0], "step {k}");
            assert_eq!(est.covariance_diagonal()[1..3], p0[1..3], "step {k}");
            assert_eq!(est.frozen()[1..], [true, true]);
        }
        if k == 150 {
            assert!(!est.frozen()[0]);
        }
    }
    assert!(est.frozen()[0], "a zero surge command freezes surge");
    assert!(est.updates() > 250);
}

/// An axis commanded just above the floor but with a vanishing regressor (no information): without the
/// bound P would grow as μ⁻ⁿ; with it every diagonal entry stays at or below `covariance_max`.
#[test]
fn covariance_is_bounded() {
    let mu = 0.9;
    let mut est = estimator(mu);
    for _ in 0..400 {
        est.update(&yaw_regression(1e-9, 1.0, 0.0));
        assert!(est.covariance_diagonal().iter().all(|p| *p <= est.config().covariance_max * (1.0 + 1e-12)));
    }
    assert!((est.covariance_diagonal()[2] - est.config().covariance_max).abs() < 1e-6);
    // A command that is not known (NaN) is no regression.
    let before = est.clone();
    est.update(&Regression { tau: Input::repeat(f64::NAN), ..yaw_regression(0.2, 0.5, 0.0) });
    assert_eq!(est, before);
}

/// The regression of the nonlinear model (E.1) against the plant it models: on a noise-free plant with a
/// constant current and Γ = (0.7, 1, 1), y = H θ holds to second order in the input (residual ≪ the fault's
/// effect), so the model's own terms are what F uses.
#[test]
fn regression_explains_the_plant() {
    let p = VehicleParams::default();
    let est = LoeEstimator::new(EstimatorConfig::default(), p.clone(), 0.2);
    let x0 = State::new(1.0, 2.0, 0.4, 0.9, 0.1, 0.05);
    let tau = Input::new(250.0, -60.0, 30.0);
    let gamma = [0.7, 1.0, 1.0];
    let dc = Vector3::new(4.0, -3.0, 0.0);
    let applied = Input::new(tau[0] * gamma[0], tau[1], tau[2]);
    let x1 = rk4(&p, &x0, &applied, &dc, 0.2, 10);
    let reg = est.regression(&x0, &tau, &x1);
    let theta = V5::new(gamma[0], gamma[1], gamma[2], dc[0] / CURRENT_SCALE, dc[1] / CURRENT_SCALE);
    let resid = (reg.y - reg.h * theta).abs().max();
    let fault_effect = (reg.h.column(0) * 0.3).abs().max();
    // The cross-axis Coriolis terms within one step leave about 1 % (a Γ̂ bias of 1 % of the loss); T_s M⁻¹ in
    // place of the model's step would leave 8 %.
    assert!(resid < 2e-2 * fault_effect, "residual {resid} vs the fault's {fault_effect}");
}

#[test]
fn bad_settings_are_refused_with_the_field() {
    for (cfg, field) in [
        (EstimatorConfig { forgetting: 0.0, ..Default::default() }, "fdi.estimator.forgetting"),
        (EstimatorConfig { forgetting: 1.01, ..Default::default() }, "fdi.estimator.forgetting"),
        (EstimatorConfig { current_forgetting: f64::NAN, ..Default::default() }, "fdi.estimator.current_forgetting"),
        (EstimatorConfig { excitation: 1.0, ..Default::default() }, "fdi.estimator.excitation"),
        (EstimatorConfig { initial_covariance: 1e4, ..Default::default() }, "fdi.estimator.initial_covariance"),
    ] {
        assert_eq!(cfg.validate().unwrap_err().field, field);
    }
    assert!(EstimatorConfig { forgetting: 1.0, ..Default::default() }.validate().is_ok());
}
