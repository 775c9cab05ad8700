//! The critic's privileged inputs (issue 37): what the simulator knows of an episode's
//! true robot and a real robot does not report, namely its actuation delay, steering lag,
//! steering and speed limits and body mismatch. Training-only: actors write them into
//! each transition's six condition bytes (docs/wire.md), a learner with
//! `privileged_critic` feeds them to its critics beside the observation, and no policy
//! ever sees them, so what runs on the robot is built from on-board inputs alone.
//!
//! Bytes (offset 410 of a record): 0: 1 when known (0 in records of schema 3 and
//! earlier); 1: delay, periods; 2: steering lag, periods; 3: time to full lock, 10 ms;
//! 4: time from rest to full speed, 20 ms; 5: body mismatch, 0.1 %. Each saturates at 255.

use crate::sim::conditions::RobotConditions;
use crate::sim::kinematics::RobotSpec;

/// Number of privileged inputs the critic takes ([`inputs`]): the "known" flag and one
/// per [`PrivilegedInput`].
pub const PRIVILEGED_DIM: usize = 1 + PrivilegedInput::ALL.len();
/// Bytes a record holds them in: part of the wire format (docs/wire.md), so stated
/// here rather than derived, and held to one byte per input at compile time.
pub const PRIVILEGED_BYTES: usize = 6;
const _: () = assert!(
    PRIVILEGED_BYTES == PRIVILEGED_DIM,
    "one record byte per input"
);

/// A quantity in `unit`s, saturating at 255 (NaN and negatives read 0).
fn quantise(x: f64, unit: f64) -> u8 {
    (x / unit).round().clamp(0.0, 255.0) as u8
}

/// The six bytes of an episode running under `c` on the assumed robot `robot` (its
/// steering range and top speed turn the slew and acceleration limits into times).
pub fn encode(c: &RobotConditions, robot: &RobotSpec) -> [u8; PRIVILEGED_BYTES] {
    // t = swing / rate: the sweep's own axes, and 0 for an instant actuator.
    let time = |swing: f64, rate: f64| if rate > 0.0 { swing / rate } else { 0.0 };
    let mut b = [0; PRIVILEGED_BYTES];
    b[0] = 1;
    for i in PrivilegedInput::ALL {
        b[i.index()] = match i {
            PrivilegedInput::Delay => c.actuation_delay.min(255) as u8,
            PrivilegedInput::Lag => c.steering_lag.min(255) as u8,
            PrivilegedInput::Lock => quantise(time(robot.max_steer, c.steering_slew), 0.01),
            PrivilegedInput::Acceleration => quantise(time(robot.max_speed, c.accel_limit), 0.02),
            PrivilegedInput::Mismatch => quantise(c.body_mismatch, 0.001),
        };
    }
    b
}

/// What the critic takes from a record's six bytes, each scaled to about [0, 1] at the
/// `robot` profile's values: known, delay / 2, lag, lock time / 0.3 s, rest to full speed
/// / 1 s, mismatch / 3 %. Unknown conditions (schema 3 records) read as all zero.
pub fn inputs(b: [u8; PRIVILEGED_BYTES]) -> [f32; PRIVILEGED_DIM] {
    let mut x = [0.0; PRIVILEGED_DIM];
    if b[0] == 0 {
        return x;
    }
    x[0] = 1.0;
    // Each input at its byte's position: the layout of [`encode`], in one place.
    for i in PrivilegedInput::ALL {
        let byte = f32::from(b[i.index()]);
        x[i.index()] = match i {
            PrivilegedInput::Delay => byte / 2.0,
            PrivilegedInput::Lag => byte,
            PrivilegedInput::Lock => byte * 0.01 / 0.3,
            PrivilegedInput::Acceleration => byte * 0.02,
            PrivilegedInput::Mismatch => byte * 0.001 / 0.03,
        };
    }
    x
}

/// One of the critic's privileged inputs after the "known" flag, by what it measures:
/// the names a config uses to hide some of them (`privileged_hidden`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PrivilegedInput {
    /// The actuation delay, periods.
    Delay,
    /// The steering lag, periods.
    Lag,
    /// The steering's time to full lock (its slew limit).
    Lock,
    /// The time from rest to full speed (the acceleration limit).
    Acceleration,
    /// The body mismatch.
    Mismatch,
}

impl PrivilegedInput {
    /// Every input, in their order in [`inputs`]' array.
    pub const ALL: [PrivilegedInput; 5] = [
        PrivilegedInput::Delay,
        PrivilegedInput::Lag,
        PrivilegedInput::Lock,
        PrivilegedInput::Acceleration,
        PrivilegedInput::Mismatch,
    ];

    /// Its position in [`inputs`]' array and in the record's bytes ([`encode`]).
    pub fn index(self) -> usize {
        match self {
            PrivilegedInput::Delay => 1,
            PrivilegedInput::Lag => 2,
            PrivilegedInput::Lock => 3,
            PrivilegedInput::Acceleration => 4,
            PrivilegedInput::Mismatch => 5,
        }
    }
}

/// [`inputs`] with each of `hidden` read as 0, the ideal robot's value: a critic that
/// knows every condition but those (an ablation of which input does what).
pub fn inputs_hiding(
    b: [u8; PRIVILEGED_BYTES],
    hidden: &[PrivilegedInput],
) -> [f32; PRIVILEGED_DIM] {
    let mut x = inputs(b);
    for h in hidden {
        x[h.index()] = 0.0;
    }
    x
}

/// Whether six record bytes are a valid encoding: unknown (all zero) or known.
pub fn valid(b: &[u8]) -> bool {
    match b.first() {
        Some(0) => b.iter().all(|&x| x == 0),
        Some(1) => true,
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robot_profile_encodes_to_its_values_and_reads_back_near_one() {
        let robot = RobotSpec::default();
        let c = RobotConditions::profile("robot").expect("the robot profile");
        let b = encode(&c, &robot);
        assert_eq!(b[0], 1);
        assert_eq!(b[1], 2, "delay 2 periods");
        assert_eq!(b[2], 1, "lag 1 period");
        // 0.645 rad at 2.15 rad/s: 0.3 s.
        let lock = robot.max_steer / 2.15;
        assert_eq!(b[3], (lock / 0.01).round() as u8);
        assert_eq!(b[5], 30, "3 % mismatch");
        let x = inputs(b);
        assert_eq!(x[0], 1.0);
        assert_eq!(x[1], 1.0);
        assert_eq!(x[2], 1.0);
        assert!((x[5] - 1.0).abs() < 1e-6);
        assert!(valid(&b));
    }

    #[test]
    fn the_ideal_robot_is_known_and_zero_and_unknown_is_all_zero() {
        let b = encode(&RobotConditions::default(), &RobotSpec::default());
        assert_eq!(b, [1, 0, 0, 0, 0, 0]);
        assert_eq!(inputs(b), [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(inputs([0; 6]), [0.0; 6]);
        assert!(valid(&[0; 6]));
        assert!(
            !valid(&[0, 1, 0, 0, 0, 0]),
            "unknown with values is malformed"
        );
        assert!(!valid(&[2, 0, 0, 0, 0, 0]), "a flag other than 0 or 1");
    }

    #[test]
    fn a_hidden_input_reads_as_the_ideal_robots_and_the_others_stay() {
        let robot = RobotSpec::default();
        let c = RobotConditions::profile("robot").expect("the robot profile");
        let b = encode(&c, &robot);
        let all = inputs(b);
        let no_delay = inputs_hiding(b, &[PrivilegedInput::Delay]);
        assert_eq!(no_delay[1], 0.0);
        assert_eq!(all[1], 1.0);
        for i in [0, 2, 3, 4, 5] {
            assert_eq!(no_delay[i], all[i], "input {i} kept");
        }
        let two = inputs_hiding(b, &[PrivilegedInput::Lag, PrivilegedInput::Mismatch]);
        assert_eq!((two[1], two[2], two[5]), (all[1], 0.0, 0.0));
        assert_eq!(inputs_hiding(b, &[]), all);
        // Each name hides its own position, and no two share one.
        let every = PrivilegedInput::ALL;
        let mut seen: Vec<usize> = every.iter().map(|h| h.index()).collect();
        seen.sort_unstable();
        assert_eq!(seen, vec![1, 2, 3, 4, 5]);
        assert_eq!(inputs_hiding(b, &every), [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn quantities_saturate_instead_of_wrapping() {
        let c = RobotConditions {
            actuation_delay: 1000,
            steering_slew: 1e-6,
            body_mismatch: 10.0,
            ..RobotConditions::default()
        };
        let b = encode(&c, &RobotSpec::default());
        assert_eq!(&b[1..], &[255, 0, 255, 0, 255]);
    }
}
