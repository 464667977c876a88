"""An independent check of the support-friction physics: a quasi-static pushing reference
written here from the principle of minimum frictional power (Mason; Peshkin & Sanderson), with
numpy and scipy, compared with the rapier simulation of the same push.

The reference moves the fingertip along the path rapier's fingertip actually took while in
contact, in steps of one control tick. At each step it finds the contact (closest outline point
to the tip centre), then the object's small displacement u = (dx, dy, dθ):

- sticking contact: the contact point moves with the finger; the one free parameter (the
  rotation) minimises the frictional power P(u) = Σ F_i |v_i(u)| over the support cells;
- if the resulting contact force leaves the finger friction cone, sliding contact: the force is
  on the cone edge e, and u minimises P subject to Wᵀu = 1 (W the wrench of e at the contact),
  scaled so that the contact keeps up with the finger along the normal.

Agreement is required within 1° and 0.15 mm at the end of contact, at 20 mm/s, for pushes along
the inward normal and for oblique ones (the direction turned off the normal, inside and outside
the finger's friction cone, so that the finger sticks or slides); and rapier's finger friction
force must stay inside its cone, on the edge exactly while the finger slides.
"""

import numpy as np
import pmet
import pytest
from scipy.optimize import minimize, minimize_scalar


def _closest(outline, p):
    a = outline
    b = np.roll(outline, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    q = a + ab * t[:, None]
    d = np.linalg.norm(q - p, axis=1)
    i = int(np.argmin(d))
    return q[i], d[i]


def _perp(v):
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


class QuasiStatic:
    def __init__(self, body_outline, cells_xy, forces, tip_radius, mu_c):
        self.outline = body_outline
        self.cells = cells_xy
        self.F = forces
        self.r = tip_radius
        self.mu_c = mu_c
        self.steps = 0
        self.sliding = 0

    def power(self, rel, u):
        # rel: world offsets of the cells from the contact point; u = (v_c, dθ) at the contact
        v = u[:2] + u[2] * _perp(rel)
        return float(np.sum(self.F * np.linalg.norm(v, axis=1)))

    def friction_force(self, rel, u):
        v = u[:2] + u[2] * _perp(rel)
        s = np.linalg.norm(v, axis=1)
        s[s == 0] = 1.0
        return -np.sum(self.F[:, None] * v / s[:, None], axis=0)

    def step(self, pose, finger, df):
        """Advance the object pose (x, y, θ) for a finger move `df` from `finger`."""
        c_, s_ = np.cos(pose[2]), np.sin(pose[2])
        R = np.array([[c_, -s_], [s_, c_]])
        world = self.outline @ R.T + pose[:2]
        c, dist = _closest(world, finger)
        if dist > self.r + 2e-6:
            return pose  # not touching
        n = (c - finger) / dist
        t = _perp(n)
        rel = self.cells @ R.T + pose[:2] - c  # cells relative to the contact point
        # sticking: the contact point moves with the finger; find the rotation
        res = minimize_scalar(lambda w: self.power(rel, np.array([df[0], df[1], w])), bracket=(-1.0, 1.0), tol=1e-12)
        u = np.array([df[0], df[1], res.x])
        fc = -self.friction_force(rel, u)  # contact force on the object
        fn, ft = fc @ n, fc @ t
        self.steps += 1
        if abs(ft) > self.mu_c * fn:
            self.sliding += 1
            # sliding: force on the cone edge on the side the stick force wanted
            e = n + np.sign(ft) * self.mu_c * t
            e /= np.linalg.norm(e)
            W = np.array([e[0], e[1], 0.0])  # wrench about the contact point: zero moment
            # min P(u) s.t. W·u = 1: u = W + N z
            N = np.linalg.svd(W[None, :])[2][1:].T
            obj = lambda z: self.power(rel, W + N @ z)  # noqa: E731
            z0 = np.linalg.lstsq(N, u / max(u @ W, 1e-300) - W, rcond=None)[0]
            z = minimize(obj, z0, method="Nelder-Mead", options={"xatol": 1e-13, "fatol": 1e-16, "maxiter": 4000}).x
            u = W + N @ z
            u *= (df @ n) / (u[:2] @ n)
        # u is the twist at the contact point; move the centre of mass accordingly
        com_rel = pose[:2] - c
        v_com = u[:2] + u[2] * _perp(com_rel)
        new = np.array([pose[0] + v_com[0], pose[1] + v_com[1], pose[2] + u[2]])
        # keep exact contact (remove the first-order drift) along the normal
        c_, s_ = np.cos(new[2]), np.sin(new[2])
        world = self.outline @ np.array([[c_, -s_], [s_, c_]]).T + new[:2]
        _, dist2 = _closest(world, finger + df)
        if dist2 < self.r:
            new[:2] += n * (self.r - dist2)
        return new


def _turned(v, degrees):
    a = np.radians(degrees)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]) @ v


def _reference_vs_rapier(scenario, u, length, seed=0, angle=0.0):
    """The push at outline position ``u`` of ``length`` m, its direction ``angle`` degrees off
    the inward normal (counter-clockwise), in rapier and in the reference."""
    sim = pmet.Sim(scenario, seed=seed)
    p, n = sim.surface_point(u)
    r = sim.push(p, _turned(n, angle), length, trace=True)
    assert r.ok, r.detail
    tr = r.trace
    contact = np.flatnonzero(tr["contact"])
    i0, i1 = contact[0], contact[-1]
    cells = sim.support_cells()
    qs = QuasiStatic(
        sim.body_outline,
        np.stack([cells["x"], cells["y"]], axis=1),
        cells["friction_force"],
        sim.tip_radius,
        sim.scenario["object"]["finger_friction"],
    )
    pose = r.pose_before.copy()
    tips = tr["tip"]
    # start from the tick before first contact, follow the tip to the last contact tick
    for i in range(i0 - 1, i1):
        pose = qs.step(pose, tips[i], tips[i + 1] - tips[i])
    sim_pose = tr["object"][i1]
    return pose, sim_pose, r, qs.sliding / max(qs.steps, 1)


def _agree(ref, got, r, what):
    dpos_mm = np.hypot(*(ref[:2] - got[:2])) * 1e3
    dth_deg = abs(np.degrees(ref[2] - got[2]))
    moved_deg = abs(np.degrees(got[2] - r.pose_before[2]))
    print(f"{what}: rotation {moved_deg:.2f} deg; |dpos| {dpos_mm:.4f} mm, |dθ| {dth_deg:.4f} deg")
    assert dpos_mm < 0.15, f"position differs by {dpos_mm:.3f} mm"
    assert dth_deg < 1.0, f"rotation differs by {dth_deg:.3f} deg (object turned {moved_deg:.2f} deg)"


CASES = [
    ("disc", 0.1),
    ("disc", 0.6),
    ("ellipse", 0.05),
    ("ellipse", 0.3),
    ("peanut", 0.1),
    ("peanut", 0.45),
    ("peanut", 0.8),
    ("peanut-sticky-small", 0.25),
    ("peanut-sticky-small", 0.1),
    ("peanut-sticky-large", 0.25),
    ("peanut-sticky-large", 0.6),
    ("kidney", 0.15),
    ("kidney", 0.6),
]
# generated tables (docs/suite.md), so that the physics holds beyond the hand-written ones: one
# of each family, on the whole footprint, 2 and 3 feet and sticky patches
SUITE_SAMPLE = [
    "suite:train/0",  # peanut, whole footprint
    "suite:train/1",  # fourier, 2 feet
    "suite:train/2",  # fourier, footprint and a sticky patch
    "suite:train/3",  # kidney, 2 feet
    "suite:train/5",  # fourier, 3 feet
    "suite:test/0",  # kidney, 2 feet and a sticky patch
    "suite:test/4",  # ellipse, 3 feet
    "suite:test-novel/0",  # crescent, 2 feet and a sticky patch
]
CASES += [(name, (0.2, 0.65)[k % 2]) for k, name in enumerate(SUITE_SAMPLE)]


@pytest.mark.parametrize("scenario,u", CASES)
def test_rapier_agrees_with_the_quasi_static_reference(scenario, u):
    ref, got, r, sliding = _reference_vs_rapier(scenario, u, 0.01)
    _agree(ref, got, r, f"{scenario} u={u}, finger sliding {sliding:.0%} of the push")


# Oblique pushes: the direction turned off the inward normal, beyond the finger's friction cone
# (±11.3° at μ = 0.2) and inside it; whether the finger then sticks or slides depends on how the
# object answers, which the reference decides for itself (its sliding share is printed).
OBLIQUE = [
    ("peanut", 0.45, 40.0),
    ("peanut", 0.45, -20.0),
    ("peanut", 0.1, 20.0),
    ("kidney", 0.15, 20.0),  # the finger sticks though the push is outside the cone
    ("kidney", 0.15, -40.0),
    ("ellipse", 0.3, -20.0),
    ("ellipse", 0.3, 40.0),
    ("disc", 0.1, 40.0),  # an oblique push turns the disc, which a normal one cannot
    ("suite:train/3", 0.2, -40.0),
    ("suite:test/0", 0.65, 30.0),
]


@pytest.mark.parametrize("scenario,u,angle", OBLIQUE)
def test_rapier_agrees_with_the_quasi_static_reference_on_oblique_pushes(scenario, u, angle):
    ref, got, r, sliding = _reference_vs_rapier(scenario, u, 0.01, angle=angle)
    _agree(ref, got, r, f"{scenario} u={u} at {angle:+.0f} deg, finger sliding {sliding:.0%} of the push")


def _friction_ratio(scenario, u, angle):
    """Rapier's finger friction over its normal force at every contact tick of the push (the
    first and last fifth left out: the contact is forming or ending), the finger's μ, and the
    reference's share of sliding steps."""
    sim = pmet.Sim(scenario, seed=0)
    p, n = sim.surface_point(u)
    r = sim.push(p, _turned(n, angle), 0.01, trace=True)
    tr = r.trace
    c = np.flatnonzero(tr["contact"])
    mid = c[len(c) // 5 : 4 * len(c) // 5]
    normal = np.linalg.norm(tr["contact_force"], axis=1)[mid]
    _, _, _, sliding = _reference_vs_rapier(scenario, u, 0.01, angle=angle)
    return tr["friction_force"][mid] / normal, sim.scenario["object"]["finger_friction"], sliding


@pytest.mark.parametrize(
    "scenario,u,angle,slides",
    [
        ("peanut", 0.45, 40.0, True),
        ("kidney", 0.15, -40.0, True),
        ("kidney", 0.15, 20.0, False),
        ("disc", 0.1, 0.0, False),
    ],
)
def test_the_finger_friction_stays_in_its_cone_and_slides_on_its_edge(scenario, u, angle, slides):
    """Coulomb at the finger, against the analytic cone |f_t| ≤ μ f_n: rapier's friction never
    leaves the cone, lies on its edge (to 2 %) while the finger slides, and inside it while the
    finger sticks; and the independent reference finds the same regime."""
    ratio, mu, ref_sliding = _friction_ratio(scenario, u, angle)
    print(f"{scenario} u={u} at {angle:+.0f} deg: |f_t|/f_n median {np.median(ratio):.4f}, max {ratio.max():.4f}")
    assert ratio.max() <= mu * (1 + 1e-3)
    on_edge = np.mean(ratio >= 0.98 * mu)
    if slides:
        assert on_edge >= 0.9 and ref_sliding >= 0.8, (on_edge, ref_sliding)
    else:
        assert on_edge == 0.0 and ref_sliding <= 0.05 and np.median(ratio) < 0.75 * mu, (on_edge, ref_sliding)


def test_reference_catches_a_wrong_friction_distribution():
    """The check can fail: swapping the support forces between the lobes breaks agreement."""
    sim = pmet.Sim("peanut-sticky-small", seed=0)
    p, n = sim.surface_point(0.1)
    r = sim.push(p, n, 0.01, trace=True)
    cells = sim.support_cells()
    xy = np.stack([cells["x"], cells["y"]], axis=1)
    wrong = QuasiStatic(
        sim.body_outline,
        xy * np.array([-1.0, 1.0]),
        cells["friction_force"],
        sim.tip_radius,
        sim.scenario["object"]["finger_friction"],
    )
    tr = r.trace
    contact = np.flatnonzero(tr["contact"])
    pose = r.pose_before.copy()
    for i in range(contact[0] - 1, contact[-1]):
        pose = wrong.step(pose, tr["tip"][i], tr["tip"][i + 1] - tr["tip"][i])
    assert abs(np.degrees(pose[2] - tr["object"][contact[-1]][2])) > 1.0
