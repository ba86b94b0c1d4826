//! Support-PC bridge (being written).
