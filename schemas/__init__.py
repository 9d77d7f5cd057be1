"""gesturebot's shared vocabulary: every message on the bus, its key, and its JSON Schema."""
from .actions import ACTIONS, ActionName
from .base import IDENTITY_QUAT, Message, Pose, Quat, Vec3
from .bt import BtNode, BtStatus
from .calibration import CalibrationPrompt
from .camera import CameraImage, ImageHand
from .domain import COMMAND_ENDED, INTENT_ENDED, OBJECT_KINDS, DomainError, domain, kinds_where
from .gesture import DYNAMIC_GESTURES, NO_GESTURE, STATIC_GESTURES, DynamicGesture, HandGesture, StaticGesture
from .hand import BONE_NAMES, FINGER_NAMES, Bone, Finger, Hand, HandFrame
from .intent import Deixis, DeixisCandidate, Feedback, Intent, IntentAlternative, Sentence, Slot
from .keys import DEFAULT_NAMESPACE, TOPICS, health_key, key, topic_of
from .robot import (CommandStatus, Grasp, Home, MoveJoints, MoveTo, Operation, Push, Release, RobotCommand,
                    RobotState, RobotTeleop, RotateWrist, SetGripper, Stop, StopRequest, Tilt)
from .replay import InputLog, NodeStart, Published, Step
from .scene import (BodyGeometry, BodyState, Geom, ObjectState, SceneObject, SceneObjects, SimGeometry, SimLinks,
                    SimState)

__all__ = [name for name in dir() if not name.startswith("_")]
