"""The ground floor: skeleton, rotations, FK, LBS, the body-model format and the SMAL loader."""
from .kinematics import bone_lengths, forward_kinematics, skinning_transforms
from .model import BodyModel, body_length, load_body_model, load_default_model
from .skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS
from .skinning import linear_blend_skinning

__all__ = ["BodyModel", "JOINT_INDEX", "JOINT_NAMES", "NUM_JOINTS", "PARENTS", "body_length", "bone_lengths",
           "forward_kinematics", "linear_blend_skinning", "load_body_model", "load_default_model",
           "skinning_transforms"]
