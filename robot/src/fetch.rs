//! Named configurations of the Fetch robot (joint name, rad or m).

/// Arm folded beside the torso, clear of a table in front: the start of every scene.
pub const TUCK: [(&str, f64); 6] = [
    ("torso_lift_joint", 0.1),
    ("shoulder_pan_joint", 1.32),
    ("shoulder_lift_joint", 1.40),
    ("upperarm_roll_joint", -0.2),
    ("elbow_flex_joint", 1.72),
    ("wrist_flex_joint", 1.66),
];

/// Arm raised in front of the robot, gripper pointing forward level at about (0.82, 0, 0.96)
/// m, 24 cm above a 72 cm table: the reference posture of the IK and the start of reaching
/// motions.
pub const READY: [(&str, f64); 6] = [
    ("torso_lift_joint", 0.15),
    ("shoulder_pan_joint", 0.0),
    ("shoulder_lift_joint", -1.0),
    ("upperarm_roll_joint", 0.0),
    ("elbow_flex_joint", 2.0),
    ("wrist_flex_joint", -1.0),
];

/// Joints a table-top task never moves: the wheels, the head and the bellows. Simulations may
/// lock them where they start.
pub const IDLE_IN_TABLE_TASKS: [&str; 5] = [
    "r_wheel_joint",
    "l_wheel_joint",
    "head_pan_joint",
    "head_tilt_joint",
    "bellows_joint",
];

/// The link the grasp frame is attached to.
pub const GRIPPER_LINK: &str = "gripper_link";

/// The finger joints, right (towards the gripper's +y) then left.
pub const FINGER_JOINTS: [&str; 2] = ["r_gripper_finger_joint", "l_gripper_finger_joint"];

/// How far each finger's inner face sits beyond its joint position from the gripper's
/// centre plane, m: the joint origin is 15.4 mm off centre and the 14 mm pad is centred
/// 7.4 mm back from it, so a face is at `q + 1.0 mm`.
pub const FINGER_FACE_INSET_M: f64 = 0.015425 - 0.0074 - 0.007;
