<!--
  A two-link planar arm for impedtool's tests and examples: its Cartesian inertia has a closed
  form (Lambda = J^-T M J^-1 with the textbook M(q) of a two-link arm; Spong, Hutchinson and
  Vidyasagar, "Robot Modeling and Control", section 7.4.1). Both joints turn about z, so
  gravity (along -z) loads neither. Link 1: 0.5 m, 2 kg, its centre of mass at 0.25 m; link 2:
  0.4 m, 1.5 kg, at 0.2 m; each a thin rod (I = m l^2 / 12 about its centre). The tip site is
  the end of link 2.
-->
<mujoco model="planar2">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005"/>
  <worldbody>
    <body name="link1">
      <joint name="shoulder" type="hinge" axis="0 0 1" range="-3 3" actuatorfrcrange="-40 40"/>
      <inertial pos="0.25 0 0" mass="2" diaginertia="0.0001 0.0416666666666667 0.0416666666666667"/>
      <body name="link2" pos="0.5 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" range="-3 3" actuatorfrcrange="-20 20"/>
        <inertial pos="0.2 0 0" mass="1.5" diaginertia="0.0001 0.02 0.02"/>
        <site name="tip" pos="0.4 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
