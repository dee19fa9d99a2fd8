<!--
  Double-pole cart (Wieland; Khan, Khan and Miller, paper Table I).

  A 1 kg cart slides along x on a 4.8 m track; two uniform thin rods are hinged
  on it side by side (not stacked) and couple only through the cart.
  qpos = (x, theta1, theta2), long pole first; theta > 0 tilts the tip toward +x
  (a positive rotation about +y takes +z toward +x). ctrl[0] is the force in N.

  Each rod: mass m, half-length l, centre of mass at l above the hinge,
  moment of inertia about its centre m (2l)^2 / 12 = m l^2 / 3 (written in full
  precision; the rod's own axis z gets a negligible inertia that no joint sees).
  Hinge friction mu_p = 2e-6 is the joint damping (viscous torque).
  Cart friction mu_c = 5e-4 is the slide joint's frictionloss (MuJoCo's soft dry
  friction; see the cross-validation report for how it compares with Coulomb).
  cgpann/physics/model.py checks every one of these numbers against cgpann/params.py.
-->
<mujoco model="double_pole_cart">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.01" integrator="RK4" gravity="0 0 -9.8">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <light pos="0 -3 4" dir="0 1 -1"/>
    <!-- Visual track, 4.8 m wide: x in [-2.4, 2.4]. It has no mass and no contacts. -->
    <geom name="track" type="box" size="2.4 0.2 0.005" pos="0 0 -0.105" rgba="0.4 0.4 0.4 1"/>
    <geom name="left_stop" type="box" size="0.01 0.2 0.05" pos="-2.41 0 -0.06" rgba="0.8 0.2 0.2 1"/>
    <geom name="right_stop" type="box" size="0.01 0.2 0.05" pos="2.41 0 -0.06" rgba="0.8 0.2 0.2 1"/>

    <body name="cart" pos="0 0 0">
      <joint name="slider" type="slide" axis="1 0 0" frictionloss="0.0005"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="0.01 0.01 0.01"/>
      <geom name="cart" type="box" size="0.15 0.12 0.05" mass="0" rgba="0.2 0.4 0.8 1"/>

      <body name="pole1" pos="0 -0.06 0.05">
        <joint name="hinge1" type="hinge" axis="0 1 0" damping="0.000002"/>
        <inertial pos="0 0 0.5" mass="0.1"
                  diaginertia="0.008333333333333333 0.008333333333333333 1e-12"/>
        <geom name="pole1" type="capsule" fromto="0 0 0 0 0 1.0" size="0.01" mass="0"
              rgba="0.9 0.6 0.1 1"/>
      </body>

      <body name="pole2" pos="0 0.06 0.05">
        <joint name="hinge2" type="hinge" axis="0 1 0" damping="0.000002"/>
        <inertial pos="0 0 0.05" mass="0.01"
                  diaginertia="8.333333333333334e-06 8.333333333333334e-06 1e-12"/>
        <geom name="pole2" type="capsule" fromto="0 0 0 0 0 0.1" size="0.008" mass="0"
              rgba="0.1 0.7 0.3 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="force" joint="slider" gear="1"/>
  </actuator>
</mujoco>
