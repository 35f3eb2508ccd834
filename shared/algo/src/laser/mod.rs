//! Laser simulation: two URG-04LX-class scanners back to back, ray casting (issue 4 §1).
