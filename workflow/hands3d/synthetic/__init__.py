"""Synthetic demo sessions: two persons at a table, four moving hands, two calibrated cameras.

``synthesize_session`` is the entry point; ``hand_model`` holds the kinematic hand, ``scene`` the
layout, motion and cameras, ``render`` the lens-exact ray-cast renderer, ``scenario`` the randomised
scenarios (rig, events, motion, appearance from a seed) that ``synthesize_session(..., scenario=...)`` renders.
"""

from hands3d.synthetic.session import synthesize_session

__all__ = ["synthesize_session"]
