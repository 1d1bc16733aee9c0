//! Analysis of §3.2: detachment, depth profiles, roughness and SSD thickness, the exponential
//! fit of broken-joint density against depth.

pub mod detach;
pub mod profiles;
