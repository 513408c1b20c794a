"""Random valid planar mechanisms for the data engine.

(The generator is being built; see issue 2.) ``Mechanism`` is the contract between the generator
and the renderer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from linknet.linkage import Linkage


@dataclass(frozen=True, eq=False)
class Mechanism:
    """An assembled 1-DOF mechanism placed in image pixels.

    - ``linkage``: joints (the assembled pose), edges, ground pivots: exactly what is labelled.
    - ``family``: e.g. ``fourbar-crank-rocker``, ``watt1``, ``stephenson3``, ``jansen``.
    - ``crank``: (ground pivot, moving joint) of the driving binary link.
    - ``extra_points`` ``(K, 2)``: points drawn like pins that are not joints (coupler tracer
      points, feet), each rigidly attached to the body ``extra_bodies[k]`` (a tuple of joints).
    - ``partial``: an unlabelled second, partial mechanism drawn beside it, or None.
    """

    linkage: Linkage
    family: str
    crank: tuple[int, int]
    extra_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    extra_bodies: tuple[tuple[int, ...], ...] = ()
    partial: Linkage | None = None
