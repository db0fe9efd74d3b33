//! Restoration of what the camera captured: the restorers (to come) and the image-quality
//! metrics ([`metrics`]) that judge a restored or rendered image against its reference.

pub mod metrics;
