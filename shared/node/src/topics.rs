//! Topics of the process graph that are not part of the sample catalogue
//! (`lodestar_msgs::topics`): the motor bridge's output to the base, and the launcher's events.

use lodestar_msgs::{Qos, Topic, VelocityCommand};

/// The command the motor bridge applies to the base (the simulator in simulation): the
/// controller's command after the bridge's watchdog and e-stop. Every sample matters in
/// lockstep, hence a deeper buffer.
pub const BASE_COMMAND: Topic<VelocityCommand> =
    Topic::new("lodestar/motor/wheel_cmd", Qos::stream(8));

/// Event the launcher rings once every process is ready: the simulator starts its clock.
pub const LAUNCH_START: &str = "lodestar/launch/start";
