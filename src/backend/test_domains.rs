//! Domains the backend's tests run, built here from `domain` alone (the backend sits
//! below `scene`). `scene`'s tests check that [`default_expansion`] is the built-in
//! default scene's domain.

use crate::domain::{Domain, EdgeBc, Profile};
use crate::lattice::units::Units;

/// The built-in default scene's expansion at domain height `l` (a multiple of 10):
/// l/d = 5, a channel `5 d` long opening into the reservoir, `3 l` long in all,
/// Re = 0.1 and tau = 1, a parabolic inlet and a convective outlet.
pub(crate) fn default_expansion(l: usize) -> Domain {
    assert_eq!(l % 10, 0, "d = l / 5 must have the parity of l");
    let (d, tau) = (l / 5, 1.0);
    let (nx, lc, y0) = (3 * l, 5 * d, (l - d) / 2);
    let u_max = Units::channel(0.1, tau, d as f64).u_ref;
    let inlet = EdgeBc::Velocity {
        u_max,
        profile: Profile::Parabolic,
    };
    let edges = [inlet, EdgeBc::Convective, EdgeBc::Wall, EdgeBc::Wall];
    let mut dom = Domain::new_box(nx, l, edges, tau);
    for y in (0..l).filter(|y| *y < y0 || *y >= y0 + d) {
        for x in 0..lc {
            let i = dom.idx(x, y);
            dom.solid[i] = true;
        }
    }
    dom
}
