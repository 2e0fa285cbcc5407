//! The built-in RM-101's profile as values, made without parsing its TOML
//! (issue 26: the parse was 0.25 M of a grasp process's 8.85 M instructions).
//! `profiles/rm101.toml` stays the source of the values: the tests compare
//! these with its parse, field for field and bit for bit
//! (`profile::tests::the_rm101_values_are_its_toml`), and fail when the
//! file changes and this does not.

use super::{
    Geometry, KinematicsSpec, Links, MotionSpec, Range, RawHome, RawLimits, RawProfile, RawSteps,
    Sonar, Straight, Timing, WristTracking,
};

/// What `toml::from_str(RM101_TOML)` gives, keys it leaves out defaulted as serde does.
pub(super) fn raw() -> RawProfile {
    RawProfile {
        name: "RM-101".to_string(),
        kinematics: KinematicsSpec::default(),
        links: Some(Links {
            upper_arm_mm: 200.0,
            forearm_mm: 150.0,
            hand_offset_mm: 0.0,
            hand_drop_mm: 0.0,
        }),
        steps: Some(RawSteps {
            waist_deg: Some(0.04),
            shoulder_deg: Some(0.04),
            elbow_deg: Some(0.08),
            wrist_deg: Some(0.05),
            grip_mm: Some(0.04),
        }),
        motors: None,
        gripper: None,
        home: Some(RawHome {
            waist_deg: Some(0.0),
            shoulder_deg: Some(45.0),
            elbow_deg: Some(45.0),
            grip_open_mm: Some(80.0),
            joints_deg: None,
        }),
        limits: Some(RawLimits {
            waist_deg: Some(Range(-120.0, 120.0)),
            shoulder_deg: Some(Range(-10.0, 130.0)),
            elbow_deg: Some(Range(0.0, 140.0)),
            wrist_deg: Some(Range(-135.0, 135.0)),
            pitch_deg: Some(Range(-90.0, 90.0)),
            roll_deg: Some(Range(-180.0, 180.0)),
            speed: Some(Range(1.0, 20.0)),
            joints_deg: None,
        }),
        straight: Some(Straight {
            min_elbow_deg: 10.0,
            min_forearm_deg: 5.0,
            line_tolerance_mm: 1.0,
            wrist: WristTracking::PerIncrement,
        }),
        geometry: Some(Geometry {
            shoulder_height_mm: 200.0,
            finger_reach_mm: 100.0,
            upper_beam_mm: 3.0,
            lower_beam_mm: 3.0,
            finger_forward_mm: 10.0,
            finger_half_height_mm: 15.0,
            finger_length_mm: 10.0,
            finger_thickness_mm: 6.0,
            palm_length_mm: 50.0,
            palm_half_height_mm: 20.0,
            max_slide_mm: 10.0,
            squeeze_mm: 0.5,
            sonar_forward_mm: 120.0,
            sonar_height_mm: 100.0,
            sonar_half_angle_deg: 2.5,
            sonar_min_mm: 15.0,
            sonar_max_mm: 600.0,
        }),
        sonar: Some(Sonar {
            slope_mm: 1.985,
            offset_mm: 94.5,
            calibrated_at_c: 31.0,
            noise_mm: 0.0,
            noise_seed: 1,
            end_residuals: false,
        }),
        default_speed: Some(10),
        timing: Timing {
            step_rate: 100,
            baud: 115_200,
            protocol: 2,
            ranging_ms: 5.0,
            no_echo_ms: 30.0,
        },
        motion: MotionSpec::default(),
        endstops: Vec::new(),
    }
}
