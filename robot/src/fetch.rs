//! The Fetch robot's facts in one place: its joint, link and frame names, its named
//! configurations (joint name, rad or m) and the constants read off its description.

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
    HEAD_TILT_JOINT,
    "bellows_joint",
];

/// The torso lift and the seven arm joints, base to wrist: what the arm's IK controls.
pub const ARM_JOINTS: [&str; 8] = [
    "torso_lift_joint",
    SHOULDER_PAN_JOINT,
    "shoulder_lift_joint",
    "upperarm_roll_joint",
    "elbow_flex_joint",
    "forearm_roll_joint",
    "wrist_flex_joint",
    "wrist_roll_joint",
];

/// The arm's first joint, which swings it about the torso.
pub const SHOULDER_PAN_JOINT: &str = "shoulder_pan_joint";

/// The joint that tips the gripper up and down at the wrist.
pub const WRIST_FLEX_JOINT: &str = "wrist_flex_joint";

/// The joint that tilts the head (and its camera) down.
pub const HEAD_TILT_JOINT: &str = "head_tilt_joint";

/// Head tilt that points the head camera at the table in front of the robot, rad.
pub const TABLE_VIEW_HEAD_TILT_RAD: f64 = 0.62;

/// The head camera's optical frame (z forward, x right, y down), in which images are taken.
pub const HEAD_CAMERA_FRAME: &str = "head_camera_rgb_optical_frame";

/// The link the grasp frame is attached to.
pub const GRIPPER_LINK: &str = "gripper_link";

/// The finger joints, right (towards the gripper's +y) then left.
pub const FINGER_JOINTS: [&str; 2] = ["r_gripper_finger_joint", "l_gripper_finger_joint"];

/// The finger links, in the order of [`FINGER_JOINTS`].
pub const FINGER_LINKS: [&str; 2] = ["r_gripper_finger_link", "l_gripper_finger_link"];

/// How far each finger's inner face sits beyond its joint position from the gripper's
/// centre plane, m: the joint origin is 15.4 mm off centre and the 14 mm pad is centred
/// 7.4 mm back from it, so a face is at `q + 1.0 mm`.
pub const FINGER_FACE_INSET_M: f64 = 0.015425 - 0.0074 - 0.007;
