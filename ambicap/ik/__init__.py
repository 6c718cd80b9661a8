"""Analytic inverse kinematics: body configurations from a 3D head and hands.

Fontmarty et al. (ICIP 2008, section 3.1) seed part of the particle cloud
around configurations computed from triangulated head and hand blobs.
:func:`ik_candidates` builds them (torso from the head, yaw from the hands or
the previous estimate, each arm by :func:`two_link_arm`, several swivels and
yaws where ambiguous); :func:`state_from_keypoints` a whole body, torso pitch,
pelvis height and leg folds included, from triangulated learned keypoints.
"""

from .arm import arm_chain_lengths, two_link_arm
from .keypoints import state_from_keypoints
from .solver import ik_candidates, swivel_of, torso_from_head, yaw_hypotheses

__all__ = [
    "arm_chain_lengths",
    "ik_candidates",
    "state_from_keypoints",
    "swivel_of",
    "torso_from_head",
    "two_link_arm",
    "yaw_hypotheses",
]
