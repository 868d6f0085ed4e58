<!--
Hermes II hexapod in a walled arena with box obstacles and an objective (beacon).

Legs, in actuator and IR order: front-left, middle-left, rear-left, front-right,
middle-right, rear-right. Each leg has a swing hinge (vertical axis, positive =
foot forward) and a lift hinge (horizontal axis, positive = foot up). An IR
rangefinder sits on top of each hip, aimed outward (front legs 30 degrees off
the heading, middle legs sideways, rear legs 150 degrees off the heading).
The beacon is a site (invisible to the rangefinders); the environment moves it.
The floor's size is the arena interior, where the environment samples poses;
world boxes (walls, obstacles) must stay axis-aligned.
Collision bits: floor 1, walls and obstacles 4. Feet and torso touch both; leg
capsules touch only walls and obstacles; robot geoms never touch each other.
-->
<mujoco model="hermes">
  <compiler angle="radian"/>
  <!-- 10 ms steps: the gait walks and turns as at 4 ms (0.339 against 0.338 m straight
       and 62.7 against 63.0 degrees at half turn in 2 s) at under half the cost. -->
  <option timestep="0.01" integrator="implicitfast"/>

  <default>
    <geom contype="1" conaffinity="1" friction="1 0.005 0.0001"/>
    <default class="wall">
      <geom type="box" contype="4" conaffinity="4" rgba="0.5 0.5 0.6 1"/>
    </default>
    <default class="robot">
      <geom contype="2" conaffinity="5"/>
      <joint damping="0.05" armature="0.002"/>
      <position kp="8" forcerange="-2 2"/>
      <default class="swing">
        <joint range="-0.7 0.7"/>
        <position ctrlrange="-0.6 0.6"/>
      </default>
      <default class="lift">
        <joint axis="0 -1 0" range="-0.6 0.9"/>
        <position ctrlrange="-0.5 0.8"/>
      </default>
      <default class="hip">
        <geom type="box" size="0.012 0.012 0.012" mass="0.02" contype="0" conaffinity="0"/>
      </default>
      <default class="leg">
        <geom type="capsule" fromto="0 0 0 0.08 0 -0.07" size="0.008" mass="0.02" conaffinity="4"/>
      </default>
      <default class="foot">
        <geom type="sphere" pos="0.08 0 -0.07" size="0.012" mass="0.01" friction="1.2 0.005 0.0001"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="1.2 1.2 0.1" rgba="0.8 0.8 0.8 1"/>
    <geom name="wall_north" class="wall" pos="0 1.25 0.1" size="1.3 0.05 0.1"/>
    <geom name="wall_south" class="wall" pos="0 -1.25 0.1" size="1.3 0.05 0.1"/>
    <geom name="wall_east" class="wall" pos="1.25 0 0.1" size="0.05 1.2 0.1"/>
    <geom name="wall_west" class="wall" pos="-1.25 0 0.1" size="0.05 1.2 0.1"/>
    <geom name="obstacle_0" class="wall" pos="0.55 0.45 0.1" size="0.12 0.2 0.1" rgba="0.7 0.4 0.3 1"/>
    <geom name="obstacle_1" class="wall" pos="-0.5 -0.4 0.1" size="0.2 0.12 0.1" rgba="0.7 0.4 0.3 1"/>
    <geom name="obstacle_2" class="wall" pos="-0.45 0.6 0.1" size="0.1 0.1 0.1" rgba="0.7 0.4 0.3 1"/>
    <site name="objective" type="cylinder" pos="0 0 0.1" size="0.03 0.1" rgba="1 0.8 0 1"/>

    <body name="torso" pos="0 0 0.085" childclass="robot">
      <freejoint name="root"/>
      <geom name="torso" type="box" size="0.12 0.06 0.02" mass="0.8" rgba="0.2 0.3 0.7 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>

      <body name="hip_fl" pos="0.09 0.06 0" euler="0 0 1.5707963">
        <joint name="swing_fl" class="swing" axis="0 0 -1"/>
        <geom class="hip"/>
        <site name="ir_fl" pos="0.02 0 0.035" zaxis="0.5 -0.8660254 0" size="0.005"/>
        <body name="leg_fl">
          <joint name="lift_fl" class="lift"/>
          <geom class="leg"/>
          <geom class="foot"/>
        </body>
      </body>
      <body name="hip_ml" pos="0 0.06 0" euler="0 0 1.5707963">
        <joint name="swing_ml" class="swing" axis="0 0 -1"/>
        <geom class="hip"/>
        <site name="ir_ml" pos="0.02 0 0.035" zaxis="1 0 0" size="0.005"/>
        <body name="leg_ml">
          <joint name="lift_ml" class="lift"/>
          <geom class="leg"/>
          <geom class="foot"/>
        </body>
      </body>
      <body name="hip_rl" pos="-0.09 0.06 0" euler="0 0 1.5707963">
        <joint name="swing_rl" class="swing" axis="0 0 -1"/>
        <geom class="hip"/>
        <site name="ir_rl" pos="0.02 0 0.035" zaxis="0.5 0.8660254 0" size="0.005"/>
        <body name="leg_rl">
          <joint name="lift_rl" class="lift"/>
          <geom class="leg"/>
          <geom class="foot"/>
        </body>
      </body>
      <body name="hip_fr" pos="0.09 -0.06 0" euler="0 0 -1.5707963">
        <joint name="swing_fr" class="swing" axis="0 0 1"/>
        <geom class="hip"/>
        <site name="ir_fr" pos="0.02 0 0.035" zaxis="0.5 0.8660254 0" size="0.005"/>
        <body name="leg_fr">
          <joint name="lift_fr" class="lift"/>
          <geom class="leg"/>
          <geom class="foot"/>
        </body>
      </body>
      <body name="hip_mr" pos="0 -0.06 0" euler="0 0 -1.5707963">
        <joint name="swing_mr" class="swing" axis="0 0 1"/>
        <geom class="hip"/>
        <site name="ir_mr" pos="0.02 0 0.035" zaxis="1 0 0" size="0.005"/>
        <body name="leg_mr">
          <joint name="lift_mr" class="lift"/>
          <geom class="leg"/>
          <geom class="foot"/>
        </body>
      </body>
      <body name="hip_rr" pos="-0.09 -0.06 0" euler="0 0 -1.5707963">
        <joint name="swing_rr" class="swing" axis="0 0 1"/>
        <geom class="hip"/>
        <site name="ir_rr" pos="0.02 0 0.035" zaxis="0.5 -0.8660254 0" size="0.005"/>
        <body name="leg_rr">
          <joint name="lift_rr" class="lift"/>
          <geom class="leg"/>
          <geom class="foot"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="swing_fl" joint="swing_fl" class="swing"/>
    <position name="lift_fl" joint="lift_fl" class="lift"/>
    <position name="swing_ml" joint="swing_ml" class="swing"/>
    <position name="lift_ml" joint="lift_ml" class="lift"/>
    <position name="swing_rl" joint="swing_rl" class="swing"/>
    <position name="lift_rl" joint="lift_rl" class="lift"/>
    <position name="swing_fr" joint="swing_fr" class="swing"/>
    <position name="lift_fr" joint="lift_fr" class="lift"/>
    <position name="swing_mr" joint="swing_mr" class="swing"/>
    <position name="lift_mr" joint="lift_mr" class="lift"/>
    <position name="swing_rr" joint="swing_rr" class="swing"/>
    <position name="lift_rr" joint="lift_rr" class="lift"/>
  </actuator>

  <sensor>
    <rangefinder name="ir_fl" site="ir_fl"/>
    <rangefinder name="ir_ml" site="ir_ml"/>
    <rangefinder name="ir_rl" site="ir_rl"/>
    <rangefinder name="ir_fr" site="ir_fr"/>
    <rangefinder name="ir_mr" site="ir_mr"/>
    <rangefinder name="ir_rr" site="ir_rr"/>
  </sensor>
</mujoco>
