"""Planning: collision world, grasps, motion planning, trajectories, next-best-view."""

from planning.collision import CollisionChecker, CollisionConfig, HandChecker
from planning.errors import (
    CartesianPathError,
    GoalInCollision,
    GraspDoesNotFit,
    NoReachableGrasp,
    PlanningError,
    PlanningInputError,
    PlanningTimeout,
    StartInCollision,
    TimeParameterizationError,
    TrajectoryCheckError,
    UnknownPlannerError,
    UnknownTargetError,
)
from planning.grasp_planner import GraspPlan, GraspPlanConfig, dense_check, plan_grasp
from planning.grasps import Grasp, GraspConfig, grasp_candidates, gripper_geometry
from planning.mbm import MBMProblem, load_mbm, mbm_panda
from planning.motion import MotionConfig, MotionPlan, MotionPlanner, planner_names
from planning.timing import TimingConfig, time_path
from planning.world import Obstacle, World, world_from_parse, world_from_truth

__all__ = [
    "CartesianPathError",
    "CollisionChecker",
    "CollisionConfig",
    "GoalInCollision",
    "Grasp",
    "GraspConfig",
    "GraspDoesNotFit",
    "GraspPlan",
    "GraspPlanConfig",
    "HandChecker",
    "MBMProblem",
    "MotionConfig",
    "MotionPlan",
    "MotionPlanner",
    "NoReachableGrasp",
    "Obstacle",
    "PlanningError",
    "PlanningInputError",
    "PlanningTimeout",
    "StartInCollision",
    "TimeParameterizationError",
    "TimingConfig",
    "TrajectoryCheckError",
    "UnknownPlannerError",
    "UnknownTargetError",
    "World",
    "dense_check",
    "grasp_candidates",
    "gripper_geometry",
    "load_mbm",
    "mbm_panda",
    "plan_grasp",
    "planner_names",
    "time_path",
    "world_from_parse",
    "world_from_truth",
]
