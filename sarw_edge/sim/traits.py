"""The simulated agents' parameters, each from a published figure, drawn per
trial from the trial's seed. None of them is tuned to reproduce the paper's
completion times; where a figure is approximate or a modelling choice, the
tables say so. The human's table comes first, the robot's after it.

The human
---------

=====================  =====================================  =================================================
parameter              per-trial draw                         source
=====================  =====================================  =================================================
walk_speed (m/s)       N(1.36, 0.10), clipped [1.1, 1.6]      Bohannon 1997, Age Ageing 26:15-19: comfortable
                                                              gait speed of adults 20-49 y, 1.34-1.47 m/s;
                                                              Browning et al. 2006, J Appl Physiol 100:390-398:
                                                              preferred speed about 1.3-1.4 m/s
walk_accel (m/s^2)     U(0.8, 1.2)                            approximate: steady speed is reached within about
                                                              two steps (~1 s) of gait initiation (Breniere &
                                                              Do 1986, J Biomech 19:1035-1040)
head_rate (deg/s)      U(70, 90)                              head yaw up to about 90 deg/s while walking:
                                                              Grossman et al. 1988, Exp Brain Res
                                                              70:470-476 (head velocities during locomotion and
                                                              voluntary head turns); approximate
stature (m)            N(1.71, 0.09)                          adult stature, mixed sexes (NCD-RisC 2016, eLife
                                                              5:e13410, about 1.64-1.78 m in high-income
                                                              countries); eye height = 0.936 stature (Drillis &
                                                              Contini 1966 segment proportions, via Winter 2009)
grab_time (s)          lognormal, median 1.5, sigma 0.3       HoloLens 1 gaze-and-air-tap selection: about 1-2 s
                                                              per target including aiming (order of magnitude of
                                                              the head-pointing-plus-gesture times on HoloLens
                                                              in Kyto et al. 2018, CHI "Pinpointing");
                                                              approximate, not a fitted value
release_time (s)       lognormal, median 1.0, sigma 0.3       the closing gesture of a drag (release of the tap
                                                              and hold) plus placing on the table; approximate,
                                                              same source as grab_time
reaction_time (s)      N(0.45, 0.08), clipped [0.25, 0.8]     choice reaction time to a visual target, about
                                                              0.35-0.5 s (Welford 1980, "Reaction Times")
reach (m)              0.9 (fixed)                            modelling choice: arm's reach (0.44 stature,
                                                              Drillis & Contini) plus the HoloLens hand-ray
                                                              interaction range; the human walks up to a
                                                              hologram before grabbing it, as a person does
pitch range (deg)      -60 .. +45 (fixed)                     active cervical flexion / extension of adults,
                                                              about 45-60 / 60-75 deg (Youdas et al. 1992, Phys
                                                              Ther 72:770-780), with some trunk bending to look
                                                              down; approximate
body_radius (m)        0.25 (fixed)                           half a shoulder breadth (about 0.4-0.45 m) plus a
                                                              margin
fov (deg)              30 x 17.5 (fixed)                      HoloLens 1, the paper (section III-C)
=====================  =====================================  =================================================

The search behaviour (scan pattern, walking gaze pitch, where to look next)
is a model, not a measured figure: see :mod:`sarw_edge.sim.human`.

The robot
---------

The paper's robot is a TurtleBot2 (Kobuki base) driven by the ROS navigation
stack with its map built beforehand by RTAB-Map. The "measured" robot
(:func:`sample_robot_traits`) runs at the limits its navigation stack runs at,
not at the base's; the "ideal" robot (:data:`IDEAL_ROBOT`, ``--robot-model
ideal``) is an idealised robot: the base's limits, a perfect pose, no
planning delay, no dwell.

=========================  ===============================  ===================================================
parameter                  measured: per-trial draw          source
=========================  ===============================  ===================================================
base limits                0.7 m/s, 180 deg/s (fixed)        Kobuki specification (Yujin Robot): maximum
                                                             translational velocity 0.7 m/s, rotational
                                                             180 deg/s; the ideal robot drives at these
max_linear (m/s)           U(0.3, 0.5)                       turtlebot/turtlebot_apps,
                                                             turtlebot_navigation/param/
                                                             dwa_local_planner_params.yaml: ``max_vel_x`` 0.3
                                                             (commit 1c682af) and 0.5 (commit 2d8833e, "Robot
                                                             Configuration Parameters - Kobuki"); the range of
                                                             the package's own releases
linear_accel (m/s^2)       min(U(0.5, 2.0), 0.6)             the same file: ``acc_lim_x`` 0.5 (1c682af) and 2.0
                                                             (2d8833e); move_base's ``cmd_vel`` goes through
                                                             the navigation velocity smoother
                                                             (turtlebot_navigation/launch/includes/
                                                             move_base.launch.xml), whose defaults limit it to
                                                             ``accel_lim_v`` 0.6 (turtlebot/turtlebot,
                                                             turtlebot_bringup/param/defaults/smoother.yaml)
max_angular (deg/s)        min(U(1.0, 5.0) rad/s, 180)       ``max_rot_vel`` 1.0 (1c682af) and 5.0 (2d8833e),
                                                             never above the base's 180 deg/s
angular_accel (rad/s^2)    U(1.0, 2.0)                       ``acc_lim_theta`` 1.0 (1c682af) and 2.0 (2d8833e);
                                                             the smoother's ``accel_lim_w`` 5.4 does not bind
goal_tolerance (m)         0.15 (fixed)                      ``xy_goal_tolerance`` 0.15 (both versions; ideal:
                                                             0.05, the simulated base's waypoint tolerance)
yaw_tolerance (rad)        0.3 (fixed)                       ``yaw_goal_tolerance`` 0.3 (both versions): the
                                                             robot turns to face what it picks or hands over
                                                             until within it (ideal: no turn)
replan_s (s)               1.0 (fixed)                       turtlebot_navigation/param/move_base_params.yaml:
                                                             ``planner_frequency`` 1.0 Hz (ideal: 3 s, the robot
                                                             agent's default)
plan_delay_s (s)           U(0, 0.2) + 0.05                  the same file: ``controller_frequency`` 5.0 Hz (a
                                                             new plan reaches the base at the controller's next
                                                             cycle, up to 0.2 s) plus a global plan's compute
                                                             time on a room-sized costmap (modelling choice,
                                                             tens of milliseconds)
loc_error_m (m)            U(0.02, 0.05)                     localisation in a prebuilt map: particle-filter
                                                             (AMCL-like) and RTAB-Map localisation indoors
                                                             reach errors of a few centimetres (Roewekaemper
                                                             et al. 2012, IROS, MCL on a laser platform; Labbe
                                                             & Michaud 2019, J Field Robot 36:416-446,
                                                             RTAB-Map); approximate, the standard deviation per
                                                             axis of a slowly varying error. Above about 0.08 m
                                                             the alignment of the headsets (a 0.12 m gate on
                                                             its first fit) no longer bootstraps: the paper's
                                                             system could not have worked so
loc_yaw_deg (deg)          U(0.5, 1.5)                       the same sources: heading errors of about a
                                                             degree; approximate
loc_tau_s (s)              2.0 (fixed)                       modelling choice: the error's correlation time
                                                             (a filter's estimate drifts and is corrected, it
                                                             does not jump each frame)
pick_dwell_s (s)           U(0.5, 1.5)                       modelling choice: from the base stopping to the
                                                             manipulation mode: move_base declaring the goal
                                                             reached (checked at ``controller_frequency``), the
                                                             robot's decision cycle and the ownership round
                                                             trip; the prototype's trigger (the footprints
                                                             meeting) itself takes no time. No published
                                                             figure
drop_dwell_s (s)           U(0.5, 1.5)                       the same, before putting a hologram on the table or
                                                             offering it to a human
radius (m)                 0.177 (fixed)                     Kobuki: 354 mm across
=========================  ===============================  ===================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HumanTraits:
    """One simulated participant. Angles in radians, lengths in metres."""

    walk_speed: float = 1.36
    walk_accel: float = 1.0
    head_rate: float = math.radians(80.0)
    eye_height: float = 0.936 * 1.71
    grab_time: float = 1.5
    release_time: float = 1.0
    reaction_time: float = 0.45
    reach: float = 0.9
    pitch_down: float = math.radians(60.0)
    pitch_up: float = math.radians(45.0)
    body_radius: float = 0.25
    #: gaze pitch while walking (looking a few steps ahead); modelling choice
    walk_pitch: float = math.radians(-12.0)


def sample_traits(rng: np.random.Generator) -> HumanTraits:
    """Draw one participant (see the module's table)."""
    stature = float(np.clip(rng.normal(1.71, 0.09), 1.50, 1.95))
    return HumanTraits(
        walk_speed=float(np.clip(rng.normal(1.36, 0.10), 1.1, 1.6)),
        walk_accel=float(rng.uniform(0.8, 1.2)),
        head_rate=math.radians(float(rng.uniform(70.0, 90.0))),
        eye_height=0.936 * stature,
        grab_time=float(1.5 * math.exp(rng.normal(0.0, 0.3))),
        release_time=float(1.0 * math.exp(rng.normal(0.0, 0.3))),
        reaction_time=float(np.clip(rng.normal(0.45, 0.08), 0.25, 0.8)),
    )


@dataclass(frozen=True)
class RobotTraits:
    """One simulated robot (see the module's second table). Angles in radians."""

    max_linear: float = 0.7
    linear_accel: float = 1.0
    max_angular: float = math.pi
    angular_accel: float = 2.0
    goal_tolerance: float = 0.05
    #: turn to face the target at a pick or a hand-over (``inf``: no turn)
    yaw_tolerance: float = math.inf
    replan_s: float = 3.0
    plan_delay_s: float = 0.0
    loc_error_m: float = 0.0
    loc_yaw: float = 0.0
    loc_tau_s: float = 2.0
    pick_dwell_s: float = 0.0
    drop_dwell_s: float = 0.0
    radius: float = 0.177


#: the idealised robot, without the measured traits: the Kobuki's limits, a
#: perfect pose, no planning delay, no dwell
IDEAL_ROBOT = RobotTraits()

#: the smoother's acceleration limit (turtlebot_bringup smoother.yaml)
SMOOTHER_ACCEL = 0.6


def sample_robot_traits(rng: np.random.Generator) -> RobotTraits:
    """Draw one TurtleBot2 as its navigation stack runs it (see the module's second table)."""
    return RobotTraits(
        max_linear=float(rng.uniform(0.3, 0.5)),
        linear_accel=min(float(rng.uniform(0.5, 2.0)), SMOOTHER_ACCEL),
        max_angular=min(float(rng.uniform(1.0, 5.0)), math.pi),
        angular_accel=float(rng.uniform(1.0, 2.0)),
        goal_tolerance=0.15,
        yaw_tolerance=0.3,
        replan_s=1.0,
        plan_delay_s=float(rng.uniform(0.0, 0.2)) + 0.05,
        loc_error_m=float(rng.uniform(0.02, 0.05)),
        loc_yaw=math.radians(float(rng.uniform(0.5, 1.5))),
        loc_tau_s=2.0,
        pick_dwell_s=float(rng.uniform(0.5, 1.5)),
        drop_dwell_s=float(rng.uniform(0.5, 1.5)),
    )
