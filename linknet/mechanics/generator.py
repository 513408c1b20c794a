"""Random valid planar mechanisms for the data engine.

Where it sits: the first stage of the synthetic data engine (issue 2). A mechanism is drawn here
as exact geometry; the renderer (``linknet.data.render``) turns it into a textbook figure or a sketch,
and its linkage becomes the label.

How one mechanism is made (every random choice from the caller's numpy Generator):

1. A family (a four-bar of one Grashof class, a Watt or Stephenson six-bar, an eight-bar, a Jansen
   or Klann leg, a random composition of dyads) builds a draft in its own units (ground link about
   1, y up): a four-bar from link lengths of its class assembled at a random crank angle, then
   dyads, ternary and quaternary plates, new ground pivots, as real designs add them.
2. The draft is checked: the bodies are exactly the maximal cliques, Grübler's DOF and the
   numerical DOF (``linknet.mechanics.kinematics``) are 1, plates are not collinear, and the crank can move
   both ways from the drawn pose.
3. It is placed: mirrored, rotated (mostly a little, so that ground stays low), scaled and moved
   to lie inside the image with a margin; joints keep a minimum distance from each other and from
   the bars they are not on.
4. Optionally a coupler tracer point, and an unlabelled partial mechanism beside it.

A draft that fails a check is redrawn (rejection sampling). Most rejections are cheap (a
dyad that cannot close, joints too crowded to keep apart at any scale that fits); the family is
drawn once, so the mix of families does not depend on how often each is rejected.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from linknet.errors import LinknetError
from linknet.mechanics.kinematics import kinematic_dof, simulate
from linknet.mechanics.linkage import Linkage, normalise_edges


@dataclass(frozen=True, eq=False)
class Mechanism:
    """An assembled 1-DOF mechanism placed in image pixels.

    - ``linkage``: joints (the assembled pose), edges, ground pivots: exactly what is labelled.
    - ``family``: e.g. ``fourbar-crank-rocker``, ``watt1``, ``stephenson3``, ``jansen``.
    - ``crank``: (ground pivot, moving joint) of the driving link: a short binary link, except
      in ``stephenson1``, whose two grounded links are both ternary plates.
    - ``extra_points`` ``(K, 2)``: points drawn like pins that are not joints (coupler tracer
      points, feet), each rigidly attached to the body ``extra_bodies[k]`` (a tuple of joints).
    - ``partial``: an unlabelled second, partial mechanism drawn beside it, or None.
    - ``bodies``: the rigid bodies (maximal cliques of ``linkage``), as the generator made them.
    """

    linkage: Linkage
    family: str
    crank: tuple[int, int]
    extra_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    extra_bodies: tuple[tuple[int, ...], ...] = ()
    partial: Linkage | None = None

    @property
    def bodies(self) -> tuple[tuple[int, ...], ...]:
        return self.linkage.bodies


# Bump when the same seed would give different mechanisms: cached datasets are regenerated.
GENERATOR_VERSION = 1

FOURBAR_CLASSES = ("crank-rocker", "double-crank", "double-rocker", "triple-rocker")

# Four-bars by Grashof class (change-point four-bars are excluded); Watt I (binary frame) and
# Watt II (ternary frame); Stephenson I (frame binary between the ternaries), II (ternary frame),
# III (frame binary in the two-binary path: non-dyadic); eight-bars with a quaternary coupler or
# an Assur triad (non-dyadic); Jansen's and Klann's legs; four-bars with 1-3 random dyads.
FAMILIES = (
    "fourbar-crank-rocker",
    "fourbar-double-crank",
    "fourbar-double-rocker",
    "fourbar-triple-rocker",
    "watt1",
    "watt2",
    "stephenson1",
    "stephenson2",
    "stephenson3",
    "eightbar-quaternary",
    "eightbar-triad",
    "jansen",
    "klann",
    "dyads",
)

# How often each family is drawn when none is asked for: four-bars and six-bars fill textbooks.
FAMILY_WEIGHTS = {
    "fourbar-crank-rocker": 3.0,
    "fourbar-double-crank": 1.0,
    "fourbar-double-rocker": 1.0,
    "fourbar-triple-rocker": 1.0,
    "watt1": 1.0,
    "watt2": 1.0,
    "stephenson1": 1.0,
    "stephenson2": 1.0,
    "stephenson3": 1.0,
    "eightbar-quaternary": 0.7,
    "eightbar-triad": 0.7,
    "jansen": 0.6,
    "klann": 0.6,
    "dyads": 1.5,
}


class _Reject(Exception):
    """A draft failed a check; draw again."""


def _unit(angle):
    return np.array([np.cos(angle), np.sin(angle)])


def _circle_intersection(p, r1, q, r2, side):
    """The point at distance r1 from p and r2 from q, left of p->q when side > 0."""
    d_vec = q - p
    d = float(np.hypot(*d_vec))
    if d < 1e-9:
        raise _Reject
    x = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d)
    h2 = r1 * r1 - x * x
    if h2 <= 0.0:
        raise _Reject
    u = d_vec / d
    n = np.array([-u[1], u[0]])
    return p + x * u + np.sign(side) * np.sqrt(h2) * n


def _angle_at(apex, p, q):
    """Angle p-apex-q in radians."""
    a, b = p - apex, q - apex
    c = float(a @ b) / max(np.hypot(*a) * np.hypot(*b), 1e-300)
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


class _Draft:
    """A mechanism under construction: joint positions (y up), bodies, ground, crank."""

    def __init__(self):
        self.points: list[np.ndarray] = []
        self.bodies: list[list[int]] = []
        self.ground: set[int] = set()
        self.crank: tuple[int, int] | None = None
        self.extra: list[tuple[np.ndarray, int]] = []  # (point, body index)

    def joint(self, p, ground=False) -> int:
        self.points.append(np.asarray(p, dtype=np.float64))
        if ground:
            self.ground.add(len(self.points) - 1)
        return len(self.points) - 1

    def body(self, *joints) -> int:
        self.bodies.append(list(joints))
        return len(self.bodies) - 1

    def p(self, j) -> np.ndarray:
        return self.points[j]

    @property
    def centroid(self):
        return np.mean(self.points, axis=0)

    @property
    def size(self):
        pts = np.asarray(self.points)
        return float(np.ptp(pts, axis=0).max())

    def bodies_of(self, j) -> list[int]:
        return [k for k, b in enumerate(self.bodies) if j in b]

    def share_body(self, i, j) -> bool:
        return any(i in b and j in b for b in self.bodies)

    def linkage(self) -> Linkage:
        edges = normalise_edges(e for b in self.bodies for e in combinations(b, 2))
        return Linkage(np.asarray(self.points), edges, sorted(self.ground))


# ---------------------------------------------------------------------------------------------
# Building blocks: a four-bar of a Grashof class, dyads, points on bodies, new ground pivots.

def _fourbar_lengths(rng: np.random.Generator, kind: str):
    """Crank a, coupler b, rocker c for a ground link d = 1 of the Grashof class ``kind``.

    Change-point four-bars (s + l = p + q) are excluded by a margin on both sides.
    """
    for _ in range(200):
        if kind == "crank-rocker":
            a, b, c = rng.uniform(0.2, 0.45), rng.uniform(0.7, 1.8), rng.uniform(0.5, 1.5)
        elif kind == "double-crank":
            a, b, c = rng.uniform(1.4, 2.4), rng.uniform(1.3, 2.6), rng.uniform(1.4, 2.6)
        elif kind == "double-rocker":
            a, b, c = rng.uniform(0.6, 1.4), rng.uniform(0.3, 0.6), rng.uniform(0.6, 1.4)
        elif kind == "triple-rocker":
            a, b, c = rng.uniform(0.4, 1.5), rng.uniform(0.5, 1.6), rng.uniform(0.4, 1.5)
        else:
            raise ValueError(f"unknown four-bar class {kind!r}")
        links = np.array([a, b, c, 1.0])
        s, l = links.min(), links.max()
        excess = s + l - (links.sum() - s - l)
        shortest = int(np.argmin(links))
        if kind == "triple-rocker":
            if excess > 0.06 * l:
                return a, b, c
        elif excess < -0.06 * l and shortest == {"crank-rocker": 0, "double-rocker": 1,
                                                  "double-crank": 3}[kind]:
            return a, b, c
    raise _Reject


def _fourbar(rng: np.random.Generator, kind: str, draft: _Draft | None = None):
    """Four-bar O-A-B-D on ground O = (0, 0), D = (1, 0): crank O-A, coupler A-B, rocker D-B.

    Assembled at a random crank angle with a transmission angle (at B) between 35 and 145 degrees,
    mostly on the open branch (B above the frame), as textbooks draw them.
    """
    a, b, c = _fourbar_lengths(rng, kind)
    draft = draft or _Draft()
    o = draft.joint([0.0, 0.0], ground=True)
    d = draft.joint([1.0, 0.0], ground=True)
    side = 1.0 if rng.random() < 0.8 else -1.0
    for _ in range(60):
        theta = rng.uniform(0.0, 2.0 * np.pi)
        pa = _unit(theta) * a
        dist = np.hypot(*(pa - draft.p(d)))
        if not abs(b - c) * 1.02 < dist < (b + c) * 0.98:
            continue
        pb = _circle_intersection(pa, b, draft.p(d), c, side)
        mu = _angle_at(pb, pa, draft.p(d))
        if np.radians(35) < mu < np.radians(145):
            break
    else:
        raise _Reject
    ja = draft.joint(pa)
    jb = draft.joint(pb)
    crank = draft.body(o, ja)
    coupler = draft.body(ja, jb)
    rocker = draft.body(d, jb)
    draft.crank = (o, ja)
    return draft, {"O": o, "A": ja, "B": jb, "D": d, "crank": crank, "coupler": coupler,
                   "rocker": rocker}


def _dyad(rng, draft: _Draft, p: int, q: int, lo=0.6, hi=1.5, away=True) -> int:
    """Join joints p and q by two binary links meeting at a new joint; returns it.

    Lengths are ``lo..hi`` times |pq| with a transmission angle between 35 and 145 degrees; the
    apex goes away from the mechanism's centre mostly, so that the figure stays readable.
    """
    pp, pq = draft.p(p), draft.p(q)
    dist = float(np.hypot(*(pq - pp)))
    if dist < 0.05:
        raise _Reject
    centre = draft.centroid
    for _ in range(30):
        l1, l2 = rng.uniform(lo, hi, size=2) * dist
        if not abs(l1 - l2) < dist < l1 + l2:
            continue
        sides = [1.0, -1.0]
        apexes = [_circle_intersection(pp, l1, pq, l2, s) for s in sides]
        if away and rng.random() < 0.75:
            k = int(np.argmax([np.hypot(*(x - centre)) for x in apexes]))
        else:
            k = int(rng.integers(2))
        apex = apexes[k]
        mu = _angle_at(apex, pp, pq)
        if np.radians(35) < mu < np.radians(145):
            r = draft.joint(apex)
            draft.body(p, r)
            draft.body(r, q)
            return r
    raise _Reject


def _point_on_body(rng, draft: _Draft, body: int, lo=0.35, hi=0.9) -> int:
    """A new joint on a body, off the line of its first two joints (a ternary/quaternary plate)."""
    b = draft.bodies[body]
    p0, p1 = draft.p(b[0]), draft.p(b[1])
    base = p1 - p0
    length = float(np.hypot(*base))
    u = base / length
    n = np.array([-u[1], u[0]])
    centre = draft.centroid
    for _ in range(20):
        t = rng.uniform(-0.2, 1.2)
        h = rng.uniform(lo, hi) * length * (1 if rng.random() < 0.5 else -1)
        pt = p0 + t * base + h * n
        if rng.random() < 0.6 and np.hypot(*(pt - centre)) < np.hypot(*(p0 + t * base - h * n - centre)):
            pt = p0 + t * base - h * n
        if all(_plate_ok(np.asarray([draft.p(i), draft.p(j), pt])) for i, j in combinations(b, 2)):
            j = draft.joint(pt)
            draft.bodies[body].append(j)
            return j
    raise _Reject


def _ground_near(rng, draft: _Draft, q: int, lo=0.7, hi=1.5, below=True) -> int:
    """A new ground pivot at ``lo..hi`` times the mechanism's size from joint q, mostly below."""
    size = max(draft.size, 0.5)
    for _ in range(20):
        if below and rng.random() < 0.8:
            ang = rng.uniform(-np.pi + 0.35, -0.35)
        else:
            ang = rng.uniform(0, 2 * np.pi)
        pt = draft.p(q) + _unit(ang) * rng.uniform(lo, hi) * size * 0.6
        if min(np.hypot(*(pt - x)) for x in draft.points) > 0.2 * size:
            return draft.joint(pt, ground=True)
    raise _Reject


def _plate_ok(tri: np.ndarray, min_aspect: float = 0.08) -> bool:
    """Triangle area over its longest side squared is above ``min_aspect`` (not collinear)."""
    a, b, c = tri
    area = 0.5 * abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    longest = max(np.sum((a - b) ** 2), np.sum((b - c) ** 2), np.sum((a - c) ** 2))
    return area > min_aspect * longest


def _random_fourbar_kind(rng):
    return FOURBAR_CLASSES[int(rng.choice(4, p=[0.55, 0.15, 0.15, 0.15]))]


# ---------------------------------------------------------------------------------------------
# Families. Each returns a draft; its crank is set.

def _family_fourbar(rng, kind):
    draft, _ = _fourbar(rng, kind)
    return draft


def _family_watt1(rng):
    # Frame binary (O, D); the coupler and the grounded rocker are ternary plates joined at B;
    # a dyad joins their third joints.
    draft, f = _fourbar(rng, "crank-rocker")
    p = _point_on_body(rng, draft, f["coupler"])
    q = _point_on_body(rng, draft, f["rocker"])
    _dyad(rng, draft, p, q)
    return draft


def _family_watt2(rng):
    # Frame ternary: two four-bars in series; the rocker plate drives a dyad to a new pivot.
    draft, f = _fourbar(rng, "crank-rocker")
    p = _point_on_body(rng, draft, f["rocker"])
    g = _ground_near(rng, draft, p)
    _dyad(rng, draft, p, g)
    return draft


def _family_stephenson1(rng):
    # Frame binary joining the two ternaries: crank plate and rocker plate, a dyad between them.
    draft, f = _fourbar(rng, "crank-rocker")
    p = _point_on_body(rng, draft, f["crank"], lo=0.6, hi=1.2)
    q = _point_on_body(rng, draft, f["rocker"])
    _dyad(rng, draft, p, q)
    return draft


def _family_stephenson2(rng):
    # Frame ternary: a coupler plate drives a dyad to a new ground pivot.
    draft, f = _fourbar(rng, "crank-rocker")
    p = _point_on_body(rng, draft, f["coupler"])
    g = _ground_near(rng, draft, p)
    _dyad(rng, draft, p, g)
    return draft


def _family_stephenson3(rng):
    """Frame binary in the two-binary path: non-dyadic (an Assur triad driven by the crank).

    Ground pivots G1 (a grounded ternary T1 = G1 a1 a2) and G2 (the crank G2-C). The floating
    ternary T2 = C b1 b2 hangs on the crank and on T1 through two binaries a1-b1, a2-b2.
    """
    draft = _Draft()
    w = rng.uniform(0.9, 1.3)
    g1 = draft.joint([0.0, 0.0], ground=True)
    g2 = draft.joint([w, rng.uniform(-0.15, 0.15)], ground=True)
    c = draft.joint(draft.p(g2) + rng.uniform(0.2, 0.35) * _unit(rng.uniform(0, 2 * np.pi)))
    # T1 stands on G1 (a1 high, a2 low and forward); T2 rises from the crank tip up and back
    # (b1 high, b2 lower towards a2), so that the binaries a1-b1 and a2-b2 run across.
    rho1 = rng.uniform(0.7, 1.0)
    a1 = draft.joint(_unit(np.radians(rng.uniform(80, 110))) * rho1)
    a2 = draft.joint(_unit(np.radians(rng.uniform(25, 55))) * rng.uniform(0.35, 0.6))
    phi1 = np.radians(rng.uniform(95, 120))
    phi2 = phi1 + np.radians(rng.uniform(35, 65))
    b1 = draft.joint(draft.p(c) + _unit(phi1) * rho1 * rng.uniform(0.9, 1.2))
    b2 = draft.joint(draft.p(c) + _unit(phi2) * rng.uniform(0.4, 0.6))
    draft.body(g2, c)
    draft.body(g1, a1, a2)
    draft.body(c, b1, b2)
    draft.body(a1, b1)
    draft.body(a2, b2)
    draft.crank = (g2, c)
    return draft


def _family_eightbar_quaternary(rng):
    # A quaternary coupler plate: one dyad to a new ground pivot, one to a point on the rocker.
    draft, f = _fourbar(rng, "crank-rocker")
    p = _point_on_body(rng, draft, f["coupler"])
    q = _point_on_body(rng, draft, f["coupler"])
    g = _ground_near(rng, draft, p)
    _dyad(rng, draft, p, g)
    s = _point_on_body(rng, draft, f["rocker"])
    _dyad(rng, draft, q, s)
    return draft


def _family_eightbar_triad(rng):
    """A four-bar plus an Assur triad (non-dyadic): a floating ternary hung by three binaries
    from the coupler, the rocker and a new ground pivot."""
    draft, f = _fourbar(rng, "crank-rocker")
    p = _point_on_body(rng, draft, f["coupler"])
    q = _point_on_body(rng, draft, f["rocker"])
    g = _ground_near(rng, draft, q)
    anchors = [p, q, g]
    corners = np.asarray([draft.p(x) for x in anchors])
    if not _plate_ok(corners, 0.12):
        raise _Reject
    # The floating plate is a shrunken, turned copy of the anchors' triangle, so that the three
    # binaries fan out to their anchors without crossing it; unturned, the three binaries would
    # meet in one point (a singular, shaky triad).
    centre = corners.mean(axis=0)
    shrink = rng.uniform(0.3, 0.5)
    spin = rng.uniform(0.3, 0.6) * rng.choice([-1.0, 1.0])
    rot = np.array([[np.cos(spin), -np.sin(spin)], [np.sin(spin), np.cos(spin)]])
    tri = [draft.joint(centre + rot @ (corner - centre) * shrink) for corner in corners]
    draft.body(*tri)
    for t, anchor in zip(tri, anchors):
        draft.body(anchor, t)
    return draft


# Theo Jansen's "holy numbers": a, l place the pivots, m is the crank, the rest are links.
_JANSEN = dict(a=38.0, b=41.5, c=39.3, d=40.1, e=55.8, f=39.4, g=36.7, h=65.7, i=49.0,
               j=50.0, k=61.9, l=7.8, m=15.0)


def _family_jansen(rng):
    """Jansen's leg (eight links) with the holy numbers perturbed by 2 percent; the foot is
    an extra point on the foot triangle."""
    n = {k: v * rng.uniform(0.98, 1.02) for k, v in _JANSEN.items()}
    draft = _Draft()
    o = draft.joint([0.0, 0.0], ground=True)
    a = draft.joint([-n["a"], -n["l"]], ground=True)
    m = draft.joint(_unit(rng.uniform(0, 2 * np.pi)) * n["m"])
    pa, pm = draft.p(a), draft.p(m)
    b = draft.joint(_circle_intersection(pm, n["j"], pa, n["b"], -1))      # upper joint
    c = draft.joint(_circle_intersection(pm, n["k"], pa, n["c"], 1))       # lower joint
    d = draft.joint(_circle_intersection(draft.p(b), n["e"], pa, n["d"], -1))  # on the plate
    e = draft.joint(_circle_intersection(draft.p(d), n["f"], draft.p(c), n["g"], -1))
    foot = _circle_intersection(draft.p(e), n["h"], draft.p(c), n["i"], -1)
    draft.body(o, m)
    draft.body(m, b)
    draft.body(m, c)
    draft.body(a, b, d)
    draft.body(a, c)
    draft.body(d, e)
    leg = draft.body(c, e)
    draft.extra.append((foot, leg))
    draft.crank = (o, m)
    return draft


def _family_klann(rng):
    """Klann's leg: a Stephenson six-bar with a ternary frame. A crank-rocker four-bar whose
    rocker pivot sits up and behind the crank drives, through a coupler plate, the leg, which
    swings on a grounded rocker above; the foot is an extra point at the end of the leg."""
    draft, f = _fourbar(rng, "crank-rocker")
    # Turn the four-bar so that the rocker pivot is up and behind the crank.
    spin = np.radians(rng.uniform(140, 170))
    rot = np.array([[np.cos(spin), -np.sin(spin)], [np.sin(spin), np.cos(spin)]])
    draft.points = [rot @ p for p in draft.points]
    c = _point_on_body(rng, draft, f["coupler"], lo=0.3, hi=0.7)
    if draft.p(c)[1] > min(draft.p(f["A"])[1], draft.p(f["B"])[1]):
        raise _Reject  # the leg's top joint hangs below the coupler
    size = draft.size
    top = draft.p(c) + _unit(np.radians(rng.uniform(75, 105))) * rng.uniform(0.9, 1.3) * size
    a2 = draft.joint(top, ground=True)
    knee = _dyad(rng, draft, c, a2, lo=0.5, hi=0.9, away=False)
    leg = draft.bodies_of(knee)[0]  # the binary c-knee, first made by _dyad
    pc, pk = draft.p(c), draft.p(knee)
    v = (pc - pk) / np.hypot(*(pc - pk))
    bend = rng.uniform(-0.35, 0.35)
    foot = pc + np.array([[np.cos(bend), -np.sin(bend)], [np.sin(bend), np.cos(bend)]]) @ v \
        * rng.uniform(0.7, 1.2) * np.hypot(*(pc - pk))
    draft.extra.append((foot, leg))
    return draft


def _family_dyads(rng):
    """A four-bar with 1-3 dyads added on existing joints, new plate points or new ground
    pivots: random compositions with binary, ternary and quaternary links."""
    draft, _ = _fourbar(rng, "crank-rocker" if rng.random() < 0.7 else _random_fourbar_kind(rng))
    for _ in range(int(rng.integers(1, 4))):
        ends = []
        for _ in range(2):
            choice = rng.random()
            moving = [k for k, b in enumerate(draft.bodies) if not set(b) <= draft.ground]
            if choice < 0.35:
                joints = [j for j in range(len(draft.points)) if j not in ends]
                ends.append(int(rng.choice(joints)))
            elif choice < 0.75 or ends and ends[0] in draft.ground:
                ends.append(_point_on_body(rng, draft, int(rng.choice(moving))))
            else:
                ends.append(_ground_near(rng, draft, ends[0] if ends else
                                         int(rng.choice(sorted(set(range(len(draft.points)))
                                                              - draft.ground)))))
        p, q = ends
        if p == q or draft.share_body(p, q) or (p in draft.ground and q in draft.ground):
            raise _Reject
        _dyad(rng, draft, p, q)
    return draft


_BUILDERS = {
    "fourbar-crank-rocker": lambda rng: _family_fourbar(rng, "crank-rocker"),
    "fourbar-double-crank": lambda rng: _family_fourbar(rng, "double-crank"),
    "fourbar-double-rocker": lambda rng: _family_fourbar(rng, "double-rocker"),
    "fourbar-triple-rocker": lambda rng: _family_fourbar(rng, "triple-rocker"),
    "watt1": _family_watt1,
    "watt2": _family_watt2,
    "stephenson1": _family_stephenson1,
    "stephenson2": _family_stephenson2,
    "stephenson3": _family_stephenson3,
    "eightbar-quaternary": _family_eightbar_quaternary,
    "eightbar-triad": _family_eightbar_triad,
    "jansen": _family_jansen,
    "klann": _family_klann,
    "dyads": _family_dyads,
}


# ---------------------------------------------------------------------------------------------
# Checks and placement.

def _check_draft(draft: _Draft, min_aspect: float) -> Linkage:
    """The draft's linkage, or :class:`_Reject` where it is not a valid 1-DOF mechanism."""
    lk = draft.linkage()
    if {tuple(sorted(b)) for b in draft.bodies} != set(lk.bodies):
        raise _Reject  # two bodies close a rigid triangle: the cliques are not the bodies
    pts = lk.joints
    for b in draft.bodies:
        for tri in combinations(b, 3):
            if not _plate_ok(pts[list(tri)], min_aspect):
                raise _Reject
    if lk.mobility() != 1 or kinematic_dof(lk) != 1:
        raise _Reject
    return lk


def _check_sweep(lk: Linkage, crank, sweep: float) -> None:
    """The crank moves ``sweep`` radians both ways from the drawn pose (the drawing is not at a
    dead point or lock-up), or :class:`_Reject`."""
    if sweep <= 0:
        return
    motion = simulate(lk, crank, steps=72, span=sweep, min_step=2e-3)
    if not motion.moving:
        raise _Reject
    lo, hi = motion.range
    theta0 = motion.angles[motion.drawn_index]
    if hi - theta0 < 0.999 * sweep or theta0 - lo < 0.999 * sweep:
        raise _Reject


def _segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(P, S)`` distance from each point to each segment a-b."""
    ab = b - a
    ap = points[:, None, :] - a[None]
    t = np.clip(np.einsum("psk,sk->ps", ap, ab) / np.maximum(np.einsum("sk,sk->s", ab, ab),
                                                             1e-300), 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2)


def _segments_cross(a1, b1, a2, b2) -> bool:
    """Whether any segment of set 1 properly crosses any of set 2."""
    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - \
            (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
    p1, q1 = a1[:, None], b1[:, None]
    p2, q2 = a2[None], b2[None]
    d1, d2 = orient(p1, q1, p2), orient(p1, q1, q2)
    d3, d4 = orient(p2, q2, p1), orient(p2, q2, q1)
    return bool(np.any((d1 * d2 < 0) & (d3 * d4 < 0)))


def _closest(joints, edges, extra) -> tuple[float, float]:
    """Closest two points (joints and extra points), closest joint to a bar it is not on."""
    pts = np.concatenate([joints, extra]) if len(extra) else joints
    diff = pts[:, None] - pts[None]
    dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    np.fill_diagonal(dist, np.inf)
    if not edges:
        return float(dist.min()), np.inf
    e = np.asarray(edges)
    d = _segment_distances(joints, joints[e[:, 0]], joints[e[:, 1]])
    index = np.arange(len(joints))[:, None]
    incident = (e[None, :, 0] == index) | (e[None, :, 1] == index)
    return float(dist.min()), float(d[~incident].min(initial=np.inf))


def _spacing_ok(joints, edges, extra, min_distance, edge_clearance) -> bool:
    """No two points closer than min_distance; no joint near a bar it is not on."""
    closest, clearance = _closest(joints, edges, extra)
    return closest >= min_distance and clearance >= edge_clearance


def _placement(rng, pts: np.ndarray, box, min_scale: float, mirror=True, tilt=True,
               min_fill=0.45):
    """A 2 x 3 affine map from draft units (y up) into ``box`` = (x0, y0, x1, y1) pixels.

    Mirror with probability 1/2; rotate by a few degrees mostly (ground stays low), sometimes
    by any angle; scale to fill ``min_fill..1`` of the box, and by at least ``min_scale``
    (what keeps the closest points apart).
    """
    flip = np.diag([-1.0 if (mirror and rng.random() < 0.5) else 1.0, -1.0])  # y up -> y down
    if not tilt:
        angle = 0.0
    elif rng.random() < 0.88:
        angle = rng.normal(0.0, np.radians(8))
    else:
        angle = rng.uniform(-np.pi, np.pi)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    lin = flip @ rot
    q = pts @ lin.T
    lo, hi = q.min(axis=0), q.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    x0, y0, x1, y1 = box
    fit = min((x1 - x0) / span[0], (y1 - y0) / span[1])
    low = max(min_fill * fit, min_scale * 1.001)
    if low > fit:
        raise _Reject
    s = rng.uniform(low, fit)
    size = span * s
    offset = np.array([rng.uniform(x0, x1 - size[0]), rng.uniform(y0, y1 - size[1])])
    t = offset - lo * s
    return np.concatenate([lin * s, t[:, None]], axis=1)


def _apply(m, pts):
    return pts @ m[:, :2].T + m[:, 2]


def _fragment(rng) -> tuple[Linkage, np.ndarray]:
    """A few connected bodies of another random mechanism (maybe with a ground pivot), in draft
    units: a partial depiction of another machine."""
    for _ in range(50):
        family = str(rng.choice(FAMILIES))
        try:
            draft = _BUILDERS[family](rng)
        except _Reject:
            continue
        lk = draft.linkage()
        bodies = list(lk.bodies)
        start = int(rng.integers(len(bodies)))
        chosen = [start]
        want = int(rng.integers(1, 4))
        while len(chosen) < want:
            joints = {j for k in chosen for j in bodies[k]}
            nxt = [k for k in range(len(bodies)) if k not in chosen and joints & set(bodies[k])]
            if not nxt:
                break
            chosen.append(int(rng.choice(nxt)))
        keep = sorted({j for k in chosen for j in bodies[k]})
        sub = lk.subgraph(keep)
        if rng.random() < 0.5:
            sub = Linkage(sub.joints, sub.edges, ())
        return sub, sub.joints
    raise _Reject


def _place_partial(rng, main: Linkage, extra: np.ndarray, box, min_distance,
                   tries: int = 30) -> Linkage | None:
    """An unlabelled fragment inside ``box``, clear of every main joint and bar."""
    main_e = np.asarray(main.edges) if main.edges else np.zeros((0, 2), dtype=int)
    main_pts = np.concatenate([main.joints, extra]) if len(extra) else main.joints
    for _ in range(tries):
        try:
            frag, pts = _fragment(rng)
            closest, clearance = _closest(pts, frag.edges, np.zeros((0, 2)))
            need = max(min_distance / max(closest, 1e-12), 0.5 * min_distance / max(clearance, 1e-12))
            m = _placement(rng, pts, box, need, min_fill=0.3)
        except _Reject:
            continue
        placed = _apply(m, pts)
        if not _spacing_ok(placed, frag.edges, np.zeros((0, 2)), min_distance, min_distance / 2):
            continue
        # Clear of the main mechanism: points apart, no point near a bar, no bars crossing.
        d = np.linalg.norm(placed[:, None] - main_pts[None], axis=2)
        if d.min() < 2 * min_distance:
            continue
        if len(main_e) and _segment_distances(placed, main.joints[main_e[:, 0]],
                                              main.joints[main_e[:, 1]]).min() < 2 * min_distance:
            continue
        if frag.edges:
            fe = np.asarray(frag.edges)
            if _segment_distances(main_pts, placed[fe[:, 0]], placed[fe[:, 1]]).min() < \
                    2 * min_distance:
                continue
            if len(main_e) and _segments_cross(placed[fe[:, 0]], placed[fe[:, 1]],
                                               main.joints[main_e[:, 0]],
                                               main.joints[main_e[:, 1]]):
                continue
        return Linkage(placed, frag.edges, frag.ground)
    return None


def random_mechanism(rng: np.random.Generator, width: int = 800, height: int = 600,
                     family: str | None = None, min_joint_distance: float = 24.0,
                     margin: float = 40.0, partial_prob: float = 0.2,
                     extra_point_prob: float = 0.3, min_plate_aspect: float = 0.08,
                     sweep_degrees: float = 10.0, full_rotation_prob: float = 0.0,
                     max_tries: int = 500) -> Mechanism:
    """A random valid, assembled 1-DOF mechanism placed inside a ``width`` x ``height`` image.

    Args:
        rng: the only source of randomness (same state, same mechanism).
        width, height: image size in pixels.
        family: one of :data:`FAMILIES`, or None to draw one by :data:`FAMILY_WEIGHTS`.
        min_joint_distance: pixels between any two joints (and extra points); a joint also keeps
            half of it from every bar it is not on.
        margin: pixels between every joint and the image border.
        partial_prob: probability of an unlabelled partial mechanism beside the main one.
        extra_point_prob: probability of a coupler tracer point (legs always have their foot).
        min_plate_aspect: triangle area over longest side squared, for every three joints of a
            plate (rejects collinear ternary links).
        sweep_degrees: the crank must move this far both ways from the drawn pose.
        full_rotation_prob: probability that a six- or eight-bar's crank must turn fully round,
            as designers want of a driven crank.
        max_tries: drafts drawn before giving up.

    Returns:
        :class:`Mechanism` in image pixels (y down).
    """
    if family is not None and family not in _BUILDERS:
        raise LinknetError(f"unknown mechanism family {family!r} (known: {', '.join(FAMILIES)})")
    inner = (margin, margin, width - margin, height - margin)
    if inner[2] - inner[0] <= 2 * min_joint_distance or inner[3] - inner[1] <= 2 * min_joint_distance:
        raise LinknetError(f"image {width} x {height} leaves no room inside a margin of {margin}")
    names = list(FAMILY_WEIGHTS)
    weights = np.asarray([FAMILY_WEIGHTS[n] for n in names])
    sweep = np.radians(sweep_degrees)
    # The family is drawn once: redrawing it on a rejection would favour the easy families.
    fam = family or names[int(rng.choice(len(names), p=weights / weights.sum()))]
    # Four-bars are assembled in their Grashof class: their cranks turn or rock by design.
    must_turn = not fam.startswith("fourbar") and rng.random() < full_rotation_prob
    for _ in range(max_tries):
        with_partial = rng.random() < partial_prob
        box, partial_box = inner, None
        if with_partial:
            # The main mechanism keeps most of the image; the fragment gets one side of it.
            x0, y0, x1, y1 = inner
            split = rng.uniform(0.62, 0.72)
            if rng.random() < 0.5:
                cut = x0 + split * (x1 - x0)
                box, partial_box = (x0, y0, cut, y1), (cut, y0, x1, y1)
            else:
                cut = x1 - split * (x1 - x0)
                box, partial_box = (cut, y0, x1, y1), (x0, y0, cut, y1)
        try:
            draft = _BUILDERS[fam](rng)
            if not draft.extra and rng.random() < extra_point_prob:
                _add_tracer(rng, draft)
            lk = _check_draft(draft, min_plate_aspect)
            extra = np.asarray([p for p, _ in draft.extra]).reshape(-1, 2)
            pts = np.concatenate([lk.joints, extra])
            closest, clearance = _closest(lk.joints, lk.edges, extra)
            need = max(min_joint_distance / max(closest, 1e-12),
                       0.5 * min_joint_distance / max(clearance, 1e-12))
            m = _placement(rng, pts, box, need,
                           tilt=fam not in ("jansen", "klann") or rng.random() < 0.5)
            placed = lk.transformed(m)
            extra_px = _apply(m, extra) if len(extra) else np.zeros((0, 2))
            if not _spacing_ok(placed.joints, placed.edges, extra_px, min_joint_distance,
                               min_joint_distance / 2):
                raise _Reject
            # Four-bars are assembled inside their class's range already.
            if not fam.startswith("fourbar"):
                _check_sweep(placed, draft.crank, sweep)
                if must_turn and not simulate(placed, draft.crank, steps=36,
                                              min_step=2e-3).full_rotation:
                    raise _Reject
        except _Reject:
            continue
        partial = None
        if partial_box is not None:
            partial = _place_partial(rng, placed, extra_px, partial_box, min_joint_distance)
        extra_bodies = tuple(tuple(sorted(draft.bodies[k])) for _, k in draft.extra)
        return Mechanism(placed, fam, tuple(int(j) for j in draft.crank), extra_px,
                         extra_bodies, partial)
    raise LinknetError(f"no valid {family or 'random'} mechanism in {max_tries} tries at "
                       f"{width} x {height} with margin {margin} and min distance "
                       f"{min_joint_distance}")


def _add_tracer(rng, draft: _Draft) -> None:
    """A coupler tracer point rigidly on a moving body that is not a crank (the coupler)."""
    moving = [k for k, b in enumerate(draft.bodies)
              if not set(b) & draft.ground]
    if not moving:
        return
    k = int(rng.choice(moving))
    b = draft.bodies[k]
    p0, p1 = draft.p(b[0]), draft.p(b[1])
    base = p1 - p0
    n = np.array([-base[1], base[0]])
    pt = p0 + rng.uniform(0.2, 0.8) * base + rng.choice([-1, 1]) * rng.uniform(0.2, 0.5) * n
    draft.extra.append((pt, k))


def build(cfg, rng: np.random.Generator, family: str | None = None) -> Mechanism:
    """:func:`random_mechanism` with the settings of a ``GeneratorConfig``."""
    return random_mechanism(rng, width=cfg.width, height=cfg.height, family=family,
                            min_joint_distance=cfg.min_joint_distance, margin=cfg.margin,
                            partial_prob=cfg.partial_mechanism_prob,
                            extra_point_prob=cfg.extra_point_prob,
                            min_plate_aspect=cfg.min_plate_aspect,
                            sweep_degrees=cfg.sweep_degrees,
                            full_rotation_prob=cfg.full_rotation_prob)
