//! Fingerprints of designs and files.

use super::{Design, Mesh};

impl Design {
    /// A fingerprint of the design's physics, `fnv1a64:` and 16 hex digits: the FNV-1a hash of
    /// its canonical TOML ([`Design::to_toml_string`]) without the name, the `[mesh]` table, the
    /// `[range]` table and the `[calibration]` terms (settings, measurements and fits, not the
    /// actuator). Datasets record it
    /// beside the design's name, so that data of one design is never taken for another's.
    ///
    /// ```
    /// let a = softkin_sim::default_design();
    /// let mut b = a.clone();
    /// b.mesh.size *= 2.0;
    /// b.name = "renamed".into();
    /// assert_eq!(a.physics_hash(), b.physics_hash());
    /// b.length *= 1.01;
    /// assert_ne!(a.physics_hash(), b.physics_hash());
    /// ```
    pub fn physics_hash(&self) -> String {
        let mut d = self.clone();
        d.name = String::new();
        d.mesh = Mesh::default();
        d.range = None;
        d.calibration = None;
        fnv1a64(d.to_toml_string().as_bytes())
    }
}

/// The FNV-1a hash of bytes as `fnv1a64:` and 16 hex digits: how designs
/// ([`Design::physics_hash`]) and dataset files (calibration provenance) are fingerprinted.
///
/// ```
/// assert_eq!(softkin_sim::design::fnv1a64(b""), "fnv1a64:cbf29ce484222325");
/// ```
pub fn fnv1a64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("fnv1a64:{h:016x}")
}
