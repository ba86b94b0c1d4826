//! Surface service (being written).
