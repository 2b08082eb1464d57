//! Unit tests of the Riccati IPM (see below).
