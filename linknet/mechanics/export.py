"""Export a recognized mechanism to pylinkage, where it is expressible.

pylinkage builds a linkage from ground points, one crank and RRR dyads (a joint placed by its
distances to two joints already placed). A mechanism is expressible when its joints can be ordered
that way: the ground pivots, the crank tip, then every other joint joined by edges to two joints
placed before it. Those that need a simultaneous solve (Stephenson III six-bars, Assur triads) are
not; linknet's own simulator moves them (linknet.mechanics.kinematics).
"""

from __future__ import annotations

import numpy as np

from linknet.errors import LinknetError
from linknet.mechanics.kinematics import crank_candidates
from linknet.mechanics.linkage import Linkage


def dyad_order(linkage: Linkage, crank: tuple[int, int] | None = None, source=None):
    """``(crank, [(joint, anchor1, anchor2), ...])`` in pylinkage's build order, or an error."""
    if crank is None:
        cands = crank_candidates(linkage)
        if not cands:
            raise LinknetError("no crank to drive: no link on a ground pivot (mark ground pivots)", source)
        crank = cands[0]
    g, m = crank
    if g not in linkage.ground or (min(g, m), max(g, m)) not in linkage.edges:
        raise LinknetError(f"crank ({g}, {m}) is not a link from a ground pivot", source)
    adj = {j: set() for j in range(linkage.num_joints)}
    for i, j in linkage.edges:
        adj[i].add(j)
        adj[j].add(i)
    placed = list(linkage.ground) + [m]
    known = set(placed)
    steps = []
    while len(known) < linkage.num_joints:
        for j in range(linkage.num_joints):
            if j in known:
                continue
            anchors = [a for a in placed if a in adj[j]]
            if len(anchors) >= 2:
                steps.append((j, anchors[0], anchors[1]))
                known.add(j)
                placed.append(j)
                break
        else:
            rest = sorted(set(range(linkage.num_joints)) - known)
            raise LinknetError(f"not expressible in pylinkage: joints {rest} cannot be placed one "
                               "dyad at a time (an Assur group of higher class); linknet animate moves it", source)
    return (g, m), steps


def to_pylinkage(linkage: Linkage, crank=None, source=None, angular_velocity: float = np.pi / 90):
    """A live ``pylinkage.Linkage`` of the mechanism (needs the optional pylinkage package)."""
    try:
        import pylinkage as pl
    except ImportError:
        raise LinknetError("pylinkage is not installed (pip install 'linknet[pylinkage]')", source) from None
    (g, m), steps = dyad_order(linkage, crank, source)
    p = linkage.joints
    comps = {k: pl.Ground(float(p[k, 0]), float(p[k, 1]), name=f"J{k}") for k in linkage.ground}
    d = p[m] - p[g]
    comps[m] = pl.Crank(anchor=comps[g], radius=float(np.hypot(*d)), angular_velocity=angular_velocity,
                        initial_angle=float(np.arctan2(d[1], d[0])), name=f"J{m}")
    for j, a, b in steps:
        comps[j] = pl.RRRDyad(anchor1=comps[a], anchor2=comps[b],
                              distance1=float(np.hypot(*(p[j] - p[a]))), distance2=float(np.hypot(*(p[j] - p[b]))),
                              x=float(p[j, 0]), y=float(p[j, 1]), name=f"J{j}")
    order = list(linkage.ground) + [m] + [j for j, _, _ in steps]
    return pl.Linkage([comps[k] for k in order], name="linknet"), order


def to_pylinkage_script(linkage: Linkage, crank=None, source=None) -> str:
    """Python source that rebuilds the mechanism in pylinkage and prints one crank turn."""
    (g, m), steps = dyad_order(linkage, crank, source)
    p = linkage.joints
    lines = ['"""A mechanism recognized by linknet, as a pylinkage model (image pixels, y down)."""',
             "import pylinkage as pl", ""]
    for k in linkage.ground:
        lines.append(f"J{k} = pl.Ground({p[k, 0]:.3f}, {p[k, 1]:.3f}, name='J{k}')")
    d = p[m] - p[g]
    lines.append(f"J{m} = pl.Crank(anchor=J{g}, radius={np.hypot(*d):.4f}, angular_velocity=0.0349066, "
                 f"initial_angle={np.arctan2(d[1], d[0]):.6f}, name='J{m}')")
    for j, a, b in steps:
        lines.append(f"J{j} = pl.RRRDyad(anchor1=J{a}, anchor2=J{b}, distance1={np.hypot(*(p[j] - p[a])):.4f}, "
                     f"distance2={np.hypot(*(p[j] - p[b])):.4f}, x={p[j, 0]:.3f}, y={p[j, 1]:.3f}, name='J{j}')")
    order = ", ".join(f"J{k}" for k in list(linkage.ground) + [m] + [j for j, _, _ in steps])
    lines += ["", f"linkage = pl.Linkage([{order}], name='linknet')", "",
              "if __name__ == '__main__':",
              "    for pose in linkage.step(iterations=180):",
              "        print(pose)", ""]
    return "\n".join(lines)
