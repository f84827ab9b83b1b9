//! Messages the protocol tests share: valid, finite, and of `n` joints.
#![allow(dead_code)] // each test binary uses some of them

use vsj_protocol::*;

/// A step request of `n` joints, seq 3 at t = 0.03.
pub fn request(n: usize) -> StepRequest {
    let mut state = PlantState::zeros(n);
    state.k = vec![3000.0; n];
    state.tau_R = vec![0.25; n];
    state.base_omega = -0.125;
    StepRequest {
        version: VERSION,
        run: "default".into(),
        seq: 3,
        t: 0.03,
        dt: 0.01,
        contact: false,
        state,
    }
}

/// A telemetry sample of `n` joints, its command without optimiser stats.
pub fn telemetry(n: usize) -> Telemetry {
    let mut state = PlantState::zeros(n);
    state.k = vec![3000.0; n];
    Telemetry {
        version: VERSION,
        run: "r".into(),
        seq: 4,
        t: 0.04,
        state,
        command: StepReply {
            version: VERSION,
            seq: 4,
            tau_d: vec![0.0; n],
            brake: vec![false; n],
            tau_r: vec![0.0; n],
            k_cmd: vec![3000.0; n],
            k_desired: vec![3000.0; n],
            theta_r_desired: vec![0.0; n],
            stats: None,
        },
        refusals: 0,
    }
}

/// A case announcement of a 2-joint case; `Finished` carries the final state and time.
pub fn announcement(phase: CasePhase) -> CaseAnnouncement {
    CaseAnnouncement {
        version: VERSION,
        run: "r".into(),
        case: "soft-grasp".into(),
        phase,
        joints: 2,
        start: 0.0,
        stop: 5.0,
        step: 0.01,
        steps: 500,
        geometry: Some(Geometry {
            base_l0: 0.5,
            link_a: vec![0.5, 0.5],
            link_b: vec![0.5, 0.5],
            k_min: Some(500.0),
            k_max: Some(3000.0),
        }),
        impact: Some(Impact {
            t0: 2.0,
            duration: 0.1,
            fx: 30.0,
            fy: 40.0,
        }),
        final_state: (phase == CasePhase::Finished).then(|| PlantState::zeros(2)),
        final_t: (phase == CasePhase::Finished).then_some(5.0),
        error: None,
    }
}
