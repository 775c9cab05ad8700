//! A replay batch as the networks take it: the observations cut to the layout's width,
//! and for a privileged critic each record's conditions beside them.

use crate::sac::SacBatch;
use deadend_common::OBS_DIM;
use deadend_common::net::replay_client::LearnerBatch;
use deadend_common::sim::privileged::{self, PRIVILEGED_DIM, PrivilegedInput};
use deadend_common::wire::ACTION_DIM;

/// A replay batch as the networks take it: each observation's first `dim` numbers (the
/// layout's; records store them [`OBS_DIM`] wide), and with `privileged` (the inputs it
/// hides) the critics' inputs: each followed by its record's privileged conditions, the
/// hidden ones read as 0.
pub(crate) fn to_sac_batch(
    b: &LearnerBatch,
    dim: usize,
    prioritized: bool,
    privileged: Option<&[PrivilegedInput]>,
    device: tch::Device,
) -> SacBatch {
    debug_assert!(dim <= OBS_DIM);
    let n = b.records.len();
    let mut obs = Vec::with_capacity(n * dim);
    let mut next = Vec::with_capacity(n * dim);
    let mut act = Vec::with_capacity(n * ACTION_DIM);
    let mut rew = Vec::with_capacity(n);
    let mut term = Vec::with_capacity(n);
    let mut conditions = Vec::with_capacity(if privileged.is_some() {
        n * PRIVILEGED_DIM
    } else {
        0
    });
    for r in &b.records {
        obs.extend_from_slice(&r.obs[..dim]);
        next.extend_from_slice(&r.next_obs[..dim]);
        act.extend_from_slice(&r.action);
        rew.push(r.reward);
        // Truncated episodes still bootstrap; only real ends stop the return.
        term.push(r.terminated as f32);
        if let Some(hidden) = privileged {
            conditions.extend_from_slice(&privileged::inputs_hiding(r.privileged, hidden));
        }
    }
    let weights = prioritized.then_some(&b.weights[..]);
    let batch = SacBatch::from_slices(n, &obs, &act, &rew, &next, &term, weights, device);
    if privileged.is_some() {
        batch.with_privileged(&conditions)
    } else {
        batch
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use deadend_common::sim::conditions::RobotConditions;
    use deadend_common::sim::kinematics::RobotSpec;
    use deadend_common::wire::TransitionRecord;

    /// Two records of the `robot` profile (delay 2, lag 1: inputs 1.0 and 1.0), the
    /// second with its first observation number set so the rows are told apart.
    fn batch() -> LearnerBatch {
        let c = RobotConditions::profile("robot").expect("the robot profile");
        let mut records = vec![TransitionRecord::zeroed(), TransitionRecord::zeroed()];
        for (i, r) in records.iter_mut().enumerate() {
            r.privileged = privileged::encode(&c, &RobotSpec::default());
            r.obs[0] = i as f32;
        }
        LearnerBatch {
            records,
            shards: vec![0, 0],
            keys: vec![0, 1],
            weights: vec![1.0, 1.0],
            prioritized: false,
        }
    }

    /// Row `i`'s privileged inputs as the critics take them (after `dim` observation numbers).
    fn critic_row(b: &SacBatch, dim: usize, i: i64) -> Vec<f32> {
        let (o, _) = b.critic_inputs.as_ref().expect("critic inputs");
        Vec::<f32>::try_from(o.get(i).narrow(0, dim as i64, PRIVILEGED_DIM as i64)).unwrap()
    }

    #[test]
    fn the_critics_read_the_conditions_with_hidden_ones_at_zero() {
        let dim = 4;
        let b = batch();
        let plain = to_sac_batch(&b, dim, false, None, tch::Device::Cpu);
        assert!(
            plain.critic_inputs.is_none(),
            "no privileged inputs unless asked"
        );
        let all = to_sac_batch(&b, dim, false, Some(&[]), tch::Device::Cpu);
        let hiding = to_sac_batch(
            &b,
            dim,
            false,
            Some(&[PrivilegedInput::Delay]),
            tch::Device::Cpu,
        );
        for i in 0..2 {
            let a = critic_row(&all, dim, i);
            let h = critic_row(&hiding, dim, i);
            assert_eq!(
                (a[0], a[1], a[2]),
                (1.0, 1.0, 1.0),
                "known, delay 2 / 2, lag 1"
            );
            assert_eq!(h[1], 0.0, "the delay hidden");
            assert_eq!((h[0], &h[2..]), (a[0], &a[2..]), "the rest as seen");
            let (o, n) = hiding.critic_inputs.as_ref().unwrap();
            // The observation comes first, and s′ takes the same conditions as s.
            assert_eq!(o.get(i).get(0).double_value(&[]), i as f64);
            assert_eq!(
                Vec::<f32>::try_from(n.get(i).narrow(0, dim as i64, PRIVILEGED_DIM as i64))
                    .unwrap(),
                h
            );
        }
    }
}
