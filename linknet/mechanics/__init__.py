"""Linkages as mechanisms: the graph and its bodies, loop-closure kinematics, the procedural
generator of assembled mechanisms, animation and pylinkage export."""
