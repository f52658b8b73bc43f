// remarl/envs/mujoco/models.hpp — our MJCF models of the Gymnasium v5 locomotion robots.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_MUJOCO_MODELS_HPP
#define REMARL_ENVS_MUJOCO_MODELS_HPP

#include <string_view>

#include "remarl/core/abi.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs::mujoco {

/// @file
/// MJCF text of HalfCheetah, Ant, Hopper, Walker2d and Swimmer, written by us from the facts of
/// specs/mamujoco.md §1.4–1.5 (timesteps, integrators, joint ranges, stiffness, damping, gears,
/// body positions and geom sizes of Gymnasium's v5 assets). Every model sets
/// `<compiler autolimits="true">` and `limited` explicitly (MuJoCo 2.2.2 rejects a `range`
/// without `limited`), names every actuator after its joint (agents are mapped by name), and
/// sets `<size nstack>` so that 64 copies need a few tens of MB (see docs/envs/mujoco.md).
/// Materials, lights and cameras are left out: nothing here renders with OpenGL.
/// The strings need no MuJoCo headers; `remarl::mujoco::load_model` compiles them.

/// HalfCheetah: planar, Euler, timestep 0.01, total mass 14 (`settotalmass`).
inline constexpr std::string_view kHalfCheetahXml = R"MJCF(<mujoco model="half_cheetah">
  <compiler angle="radian" coordinate="local" inertiafromgeom="true" settotalmass="14" autolimits="true"/>
  <size nstack="60000" nconmax="40" njmax="160"/>
  <option gravity="0 0 -9.81" timestep="0.01"/>
  <default>
    <joint armature=".1" damping=".01" limited="true" solimplimit="0 .8 .03" solreflimit=".02 1" stiffness="8"/>
    <geom conaffinity="0" condim="3" contype="1" friction=".4 .1 .1" solimp="0.0 0.8 0.01" solref="0.02 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" conaffinity="1" condim="3" pos="0 0 0" size="40 40 40"/>
    <body name="torso" pos="0 0 .7">
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 0" armature="0" damping="0" stiffness="0" limited="false"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 0" armature="0" damping="0" stiffness="0" limited="false"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0" armature="0" damping="0" stiffness="0" limited="false"/>
      <geom name="torso" type="capsule" fromto="-.5 0 0 .5 0 0" size="0.046"/>
      <geom name="head" type="capsule" pos=".6 0 .1" axisangle="0 1 0 .87" size="0.046 .15"/>
      <body name="bthigh" pos="-.5 0 0">
        <joint name="bthigh" type="hinge" axis="0 1 0" pos="0 0 0" range="-.52 1.05" stiffness="240" damping="6"/>
        <geom name="bthigh" type="capsule" pos=".1 0 -.13" axisangle="0 1 0 -3.8" size="0.046 .145"/>
        <body name="bshin" pos=".16 0 -.25">
          <joint name="bshin" type="hinge" axis="0 1 0" pos="0 0 0" range="-.785 .785" stiffness="180" damping="4.5"/>
          <geom name="bshin" type="capsule" pos="-.14 0 -.07" axisangle="0 1 0 -2.03" size="0.046 .15"/>
          <body name="bfoot" pos="-.28 0 -.14">
            <joint name="bfoot" type="hinge" axis="0 1 0" pos="0 0 0" range="-.4 .785" stiffness="120" damping="3"/>
            <geom name="bfoot" type="capsule" pos=".03 0 -.097" axisangle="0 1 0 -.27" size="0.046 .094"/>
          </body>
        </body>
      </body>
      <body name="fthigh" pos=".5 0 0">
        <joint name="fthigh" type="hinge" axis="0 1 0" pos="0 0 0" range="-1 .7" stiffness="180" damping="4.5"/>
        <geom name="fthigh" type="capsule" pos="-.07 0 -.12" axisangle="0 1 0 .52" size="0.046 .133"/>
        <body name="fshin" pos="-.14 0 -.24">
          <joint name="fshin" type="hinge" axis="0 1 0" pos="0 0 0" range="-1.2 .87" stiffness="120" damping="3"/>
          <geom name="fshin" type="capsule" pos=".065 0 -.09" axisangle="0 1 0 -.6" size="0.046 .106"/>
          <body name="ffoot" pos=".13 0 -.18">
            <joint name="ffoot" type="hinge" axis="0 1 0" pos="0 0 0" range="-.5 .5" stiffness="60" damping="1.5"/>
            <geom name="ffoot" type="capsule" pos=".045 0 -.07" axisangle="0 1 0 -.6" size="0.046 .07"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="bthigh" joint="bthigh" gear="120"/>
    <motor name="bshin" joint="bshin" gear="90"/>
    <motor name="bfoot" joint="bfoot" gear="60"/>
    <motor name="fthigh" joint="fthigh" gear="120"/>
    <motor name="fshin" joint="fshin" gear="60"/>
    <motor name="ffoot" joint="ffoot" gear="30"/>
  </actuator>
</mujoco>
)MJCF";

/// Ant: free-floating torso with four two-joint legs, RK4, timestep 0.01. Body ids: 1 torso,
/// 2/5/8/11 leg roots, 3/6/9/12 aux_1..4, 4/7/10/13 the (unnamed in Gymnasium) ankle bodies,
/// which we name ankle_body_i. The actuator order (hip_4, ankle_4, hip_1, ...) is Gymnasium's.
inline constexpr std::string_view kAntXml = R"MJCF(<mujoco model="ant">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true" autolimits="true"/>
  <size nstack="100000" nconmax="60" njmax="300"/>
  <option integrator="RK4" timestep="0.01"/>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom conaffinity="0" condim="3" density="5.0" friction="1 0.5 0.5" margin="0.01"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" conaffinity="1" condim="3" pos="0 0 0" size="40 40 40"/>
    <body name="torso" pos="0 0 0.75">
      <geom name="torso_geom" type="sphere" pos="0 0 0" size="0.25"/>
      <joint name="root" type="free" pos="0 0 0" armature="0" damping="0" limited="false" margin="0.01"/>
      <body name="front_left_leg" pos="0 0 0">
        <geom name="aux_1_geom" type="capsule" fromto="0.0 0.0 0.0 0.2 0.2 0.0" size="0.08"/>
        <body name="aux_1" pos="0.2 0.2 0">
          <joint name="hip_1" type="hinge" axis="0 0 1" pos="0.0 0.0 0.0" range="-30 30"/>
          <geom name="left_leg_geom" type="capsule" fromto="0.0 0.0 0.0 0.2 0.2 0.0" size="0.08"/>
          <body name="ankle_body_1" pos="0.2 0.2 0">
            <joint name="ankle_1" type="hinge" axis="-1 1 0" pos="0.0 0.0 0.0" range="30 70"/>
            <geom name="left_ankle_geom" type="capsule" fromto="0.0 0.0 0.0 0.4 0.4 0.0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="front_right_leg" pos="0 0 0">
        <geom name="aux_2_geom" type="capsule" fromto="0.0 0.0 0.0 -0.2 0.2 0.0" size="0.08"/>
        <body name="aux_2" pos="-0.2 0.2 0">
          <joint name="hip_2" type="hinge" axis="0 0 1" pos="0.0 0.0 0.0" range="-30 30"/>
          <geom name="right_leg_geom" type="capsule" fromto="0.0 0.0 0.0 -0.2 0.2 0.0" size="0.08"/>
          <body name="ankle_body_2" pos="-0.2 0.2 0">
            <joint name="ankle_2" type="hinge" axis="1 1 0" pos="0.0 0.0 0.0" range="-70 -30"/>
            <geom name="right_ankle_geom" type="capsule" fromto="0.0 0.0 0.0 -0.4 0.4 0.0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="back_leg" pos="0 0 0">
        <geom name="aux_3_geom" type="capsule" fromto="0.0 0.0 0.0 -0.2 -0.2 0.0" size="0.08"/>
        <body name="aux_3" pos="-0.2 -0.2 0">
          <joint name="hip_3" type="hinge" axis="0 0 1" pos="0.0 0.0 0.0" range="-30 30"/>
          <geom name="back_leg_geom" type="capsule" fromto="0.0 0.0 0.0 -0.2 -0.2 0.0" size="0.08"/>
          <body name="ankle_body_3" pos="-0.2 -0.2 0">
            <joint name="ankle_3" type="hinge" axis="-1 1 0" pos="0.0 0.0 0.0" range="-70 -30"/>
            <geom name="third_ankle_geom" type="capsule" fromto="0.0 0.0 0.0 -0.4 -0.4 0.0" size="0.08"/>
          </body>
        </body>
      </body>
      <body name="right_back_leg" pos="0 0 0">
        <geom name="aux_4_geom" type="capsule" fromto="0.0 0.0 0.0 0.2 -0.2 0.0" size="0.08"/>
        <body name="aux_4" pos="0.2 -0.2 0">
          <joint name="hip_4" type="hinge" axis="0 0 1" pos="0.0 0.0 0.0" range="-30 30"/>
          <geom name="rightback_leg_geom" type="capsule" fromto="0.0 0.0 0.0 0.2 -0.2 0.0" size="0.08"/>
          <body name="ankle_body_4" pos="0.2 -0.2 0">
            <joint name="ankle_4" type="hinge" axis="1 1 0" pos="0.0 0.0 0.0" range="30 70"/>
            <geom name="fourth_ankle_geom" type="capsule" fromto="0.0 0.0 0.0 0.4 -0.4 0.0" size="0.08"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip_4" joint="hip_4" ctrllimited="true" ctrlrange="-1.0 1.0" gear="150"/>
    <motor name="ankle_4" joint="ankle_4" ctrllimited="true" ctrlrange="-1.0 1.0" gear="150"/>
    <motor name="hip_1" joint="hip_1" ctrllimited="true" ctrlrange="-1.0 1.0" gear="150"/>
    <motor name="ankle_1" joint="ankle_1" ctrllimited="true" ctrlrange="-1.0 1.0" gear="150"/>
    <motor name="hip_2" joint="hip_2" ctrllimited="true" ctrlrange="-1.0 1.0" gear="150"/>
    <motor name="ankle_2" joint="ankle_2" ctrllimited="true" ctrlrange="-1.0 1.0" gear="150"/>
    <motor name="hip_3" joint="hip_3" ctrllimited="true" ctrlrange="-1.0 1.0" gear="150"/>
    <motor name="ankle_3" joint="ankle_3" ctrllimited="true" ctrlrange="-1.0 1.0" gear="150"/>
  </actuator>
</mujoco>
)MJCF";

/// Hopper: planar one-legged robot, RK4, timestep 0.002. rootz has ref 1.25, so qpos[1] is the
/// absolute torso height (the healthy rule reads it).
inline constexpr std::string_view kHopperXml = R"MJCF(<mujoco model="hopper">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true" autolimits="true"/>
  <size nstack="60000" nconmax="40" njmax="160"/>
  <option integrator="RK4" timestep="0.002"/>
  <default>
    <joint armature="1" damping="1" limited="true"/>
    <geom conaffinity="1" condim="1" contype="1" margin="0.001" solimp=".8 .8 .01" solref=".02 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" conaffinity="1" condim="3" pos="0 0 0" size="20 20 .125"/>
    <body name="torso" pos="0 0 1.25">
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 -1.25" armature="0" damping="0" stiffness="0" limited="false"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 -1.25" ref="1.25" armature="0" damping="0" stiffness="0" limited="false"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0" armature="0" damping="0" stiffness="0" limited="false"/>
      <geom name="torso_geom" type="capsule" size="0.05 0.2" friction="0.9"/>
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-150 0"/>
        <geom name="thigh_geom" type="capsule" pos="0 0 -0.225" size="0.05 0.225" friction="0.9"/>
        <body name="leg" pos="0 0 -0.7">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-150 0"/>
          <geom name="leg_geom" type="capsule" size="0.04 0.25" friction="0.9"/>
          <body name="foot" pos="0.13 0 -0.35">
            <joint name="foot_joint" type="hinge" axis="0 -1 0" pos="-0.13 0 0.1" range="-45 45"/>
            <geom name="foot_geom" type="capsule" pos="-0.065 0 0.1" quat="0.70710678118654757 0 -0.70710678118654746 0" size="0.06 0.195" friction="2.0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="thigh_joint" joint="thigh_joint" ctrllimited="true" ctrlrange="-1.0 1.0" gear="200.0"/>
    <motor name="leg_joint" joint="leg_joint" ctrllimited="true" ctrlrange="-1.0 1.0" gear="200.0"/>
    <motor name="foot_joint" joint="foot_joint" ctrllimited="true" ctrlrange="-1.0 1.0" gear="200.0"/>
  </actuator>
</mujoco>
)MJCF";

/// Walker2d (v5 asset): the Hopper layout with two legs hanging from the torso; both feet have
/// friction 1.9 (v5). RK4, timestep 0.002.
inline constexpr std::string_view kWalker2dXml = R"MJCF(<mujoco model="walker2d">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true" autolimits="true"/>
  <size nstack="60000" nconmax="40" njmax="160"/>
  <option integrator="RK4" timestep="0.002"/>
  <default>
    <joint armature="0.01" damping=".1" limited="true"/>
    <geom conaffinity="0" condim="3" contype="1" density="1000" friction=".7 .1 .1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" conaffinity="1" condim="3" pos="0 0 0" size="40 40 40"/>
    <body name="torso" pos="0 0 1.25">
      <joint name="rootx" type="slide" axis="1 0 0" pos="0 0 -1.25" armature="0" damping="0" stiffness="0" limited="false"/>
      <joint name="rootz" type="slide" axis="0 0 1" pos="0 0 -1.25" ref="1.25" armature="0" damping="0" stiffness="0" limited="false"/>
      <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0" armature="0" damping="0" stiffness="0" limited="false"/>
      <geom name="torso_geom" type="capsule" size="0.05 0.2" friction="0.9"/>
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-150 0"/>
        <geom name="thigh_geom" type="capsule" pos="0 0 -0.225" size="0.05 0.225" friction="0.9"/>
        <body name="leg" pos="0 0 -0.7">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-150 0"/>
          <geom name="leg_geom" type="capsule" size="0.04 0.25" friction="0.9"/>
          <body name="foot" pos="0.2 0 -0.35">
            <joint name="foot_joint" type="hinge" axis="0 -1 0" pos="-0.2 0 0.1" range="-45 45"/>
            <geom name="foot_geom" type="capsule" pos="-0.1 0 0.1" quat="0.70710678118654757 0 -0.70710678118654746 0" size="0.06 0.1" friction="1.9"/>
          </body>
        </body>
      </body>
      <body name="thigh_left" pos="0 0 -0.2">
        <joint name="thigh_left_joint" type="hinge" axis="0 -1 0" pos="0 0 0" range="-150 0"/>
        <geom name="thigh_left_geom" type="capsule" pos="0 0 -0.225" size="0.05 0.225" friction="0.9"/>
        <body name="leg_left" pos="0 0 -0.7">
          <joint name="leg_left_joint" type="hinge" axis="0 -1 0" pos="0 0 0.25" range="-150 0"/>
          <geom name="leg_left_geom" type="capsule" size="0.04 0.25" friction="0.9"/>
          <body name="foot_left" pos="0.2 0 -0.35">
            <joint name="foot_left_joint" type="hinge" axis="0 -1 0" pos="-0.2 0 0.1" range="-45 45"/>
            <geom name="foot_left_geom" type="capsule" pos="-0.1 0 0.1" quat="0.70710678118654757 0 -0.70710678118654746 0" size="0.06 0.1" friction="1.9"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="thigh_joint" joint="thigh_joint" ctrllimited="true" ctrlrange="-1.0 1.0" gear="100"/>
    <motor name="leg_joint" joint="leg_joint" ctrllimited="true" ctrlrange="-1.0 1.0" gear="100"/>
    <motor name="foot_joint" joint="foot_joint" ctrllimited="true" ctrlrange="-1.0 1.0" gear="100"/>
    <motor name="thigh_left_joint" joint="thigh_left_joint" ctrllimited="true" ctrlrange="-1.0 1.0" gear="100"/>
    <motor name="leg_left_joint" joint="leg_left_joint" ctrllimited="true" ctrlrange="-1.0 1.0" gear="100"/>
    <motor name="foot_left_joint" joint="foot_left_joint" ctrllimited="true" ctrlrange="-1.0 1.0" gear="100"/>
  </actuator>
</mujoco>
)MJCF";

/// Swimmer: three capsules in a viscous fluid (viscosity 0.1, density 4000), RK4, timestep
/// 0.01, no contacts (`collision="predefined"`, contype 0). The spec gives only the v5
/// parameters; the link geometry (three 1 m capsules of radius 0.1, motor gear 150, joint
/// range ±100°) is Gymnasium's well-known swimmer asset.
inline constexpr std::string_view kSwimmerXml = R"MJCF(<mujoco model="swimmer">
  <compiler angle="degree" coordinate="local" inertiafromgeom="true" autolimits="true"/>
  <size nstack="20000" nconmax="10" njmax="40"/>
  <option collision="predefined" density="4000" integrator="RK4" timestep="0.01" viscosity="0.1"/>
  <default>
    <geom conaffinity="0" condim="1" contype="0"/>
    <joint armature="0.1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" conaffinity="1" condim="3" pos="0 0 -0.1" size="40 40 0.1"/>
    <body name="torso" pos="0 0 0">
      <geom name="front" type="capsule" density="1000" fromto="1.5 0 0 0.5 0 0" size="0.1"/>
      <joint name="slider1" type="slide" axis="1 0 0" pos="0 0 0" limited="false"/>
      <joint name="slider2" type="slide" axis="0 1 0" pos="0 0 0" limited="false"/>
      <joint name="free_body_rot" type="hinge" axis="0 0 1" pos="0 0 0" limited="false"/>
      <body name="mid" pos="0.5 0 0">
        <geom name="mid" type="capsule" density="1000" fromto="0 0 0 -1 0 0" size="0.1"/>
        <joint name="motor1_rot" type="hinge" axis="0 0 1" pos="0 0 0" limited="true" range="-100 100"/>
        <body name="back" pos="-1 0 0">
          <geom name="back" type="capsule" density="1000" fromto="0 0 0 -1 0 0" size="0.1"/>
          <joint name="motor2_rot" type="hinge" axis="0 0 1" pos="0 0 0" limited="true" range="-100 100"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor1_rot" joint="motor1_rot" ctrllimited="true" ctrlrange="-1 1" gear="150.0"/>
    <motor name="motor2_rot" joint="motor2_rot" ctrllimited="true" ctrlrange="-1 1" gear="150.0"/>
  </actuator>
</mujoco>
)MJCF";

}  // namespace remarl::envs::mujoco

#endif  // REMARL_ENVS_MUJOCO_MODELS_HPP
