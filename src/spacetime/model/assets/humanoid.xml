<!-- spacetime's humanoid (P5): 70 kg, 1.75 m, segment masses, lengths, centres of mass and radii of
     gyration from Winter's anthropometric tables (Biomechanics and Motor Control of Human Movement,
     table 4.1; fractions of body mass M = 70 kg and height H = 1.75 m). A free root at the pelvis;
     lumbar, shoulders and hips are ball joints; neck, elbows and knees hinges; each ankle two hinges
     (pitch, roll): nv = 30. Feet are boxes with a contact site at each corner of the sole. Sites at
     the wrists, the balls of the feet, the middles of the toes' and heels' edges and the top of the
     head are motion capture markers (spacetime.mocap); a foot that pivots stands on the middle of
     its heel or toe. x forward, y left, z up; standing, the soles are at z = 0 and the feet 0.2 m
     apart. -->
<mujoco model="humanoid">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.002"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.8 0.6 0.45 1"/>
    <joint damping="0" armature="0"/>
    <site size="0.01"/>
  </default>
  <worldbody>
    <!-- pelvis 0.142 M; hip joints 0.1 m below its origin, 0.1 m to each side -->
    <body name="pelvis" pos="0 0 0.998">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="9.94" diaginertia="0.085 0.066 0.095"/>
      <geom type="capsule" fromto="0 -0.1 -0.03 0 0.1 -0.03" size="0.09"/>
      <!-- abdomen + thorax 0.355 M, lumbar to shoulders 0.40 m, centre of mass 0.18 m up -->
      <body name="torso" pos="0 0 0.06">
        <joint name="lumbar" type="ball" range="0 0.8"/>
        <inertial pos="0 0 0.18" mass="24.85" diaginertia="0.95 0.75 0.3"/>
        <geom type="capsule" fromto="0 0 0.02 0 0 0.36" size="0.13"/>
        <!-- head and neck 0.081 M: neck 0.42 m above the lumbar joint, centre of mass 0.12 m up -->
        <body name="head" pos="0 0 0.42">
          <joint name="neck" type="hinge" axis="0 1 0" range="-0.8 0.8"/>
          <inertial pos="0 0 0.12" mass="5.67" diaginertia="0.035 0.035 0.02"/>
          <geom type="sphere" pos="0 0 0.13" size="0.1"/>
          <site name="head_top" pos="0 0 0.23"/>
        </body>
        <!-- upper arm 0.028 M, 0.186 H = 0.326 m, centre of mass 0.436 L, radius of gyration 0.322 L -->
        <body name="upper_arm_left" pos="0 0.18 0.38">
          <joint name="shoulder_left" type="ball" range="0 2.8"/>
          <inertial pos="0 0 -0.142" mass="1.96" diaginertia="0.0216 0.0216 0.002"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.045"/>
          <!-- forearm and hand 0.022 M, 0.446 m; centre of mass 0.2 m from the elbow -->
          <body name="forearm_left" pos="0 0 -0.326">
            <joint name="elbow_left" type="hinge" axis="0 1 0" range="-2.6 0"/>
            <inertial pos="0 0 -0.2" mass="1.54" diaginertia="0.0205 0.0205 0.0012"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.035"/>
            <site name="wrist_left" pos="0 0 -0.256"/>
          </body>
        </body>
        <body name="upper_arm_right" pos="0 -0.18 0.38">
          <joint name="shoulder_right" type="ball" range="0 2.8"/>
          <inertial pos="0 0 -0.142" mass="1.96" diaginertia="0.0216 0.0216 0.002"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.045"/>
          <body name="forearm_right" pos="0 0 -0.326">
            <joint name="elbow_right" type="hinge" axis="0 1 0" range="-2.6 0"/>
            <inertial pos="0 0 -0.2" mass="1.54" diaginertia="0.0205 0.0205 0.0012"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.035"/>
            <site name="wrist_right" pos="0 0 -0.256"/>
          </body>
        </body>
      </body>
      <!-- thigh 0.100 M, 0.245 H = 0.429 m, centre of mass 0.433 L, radius of gyration 0.323 L -->
      <body name="thigh_left" pos="0 0.1 -0.1">
        <joint name="hip_left" type="ball" range="0 2.2"/>
        <inertial pos="0 0 -0.186" mass="7.0" diaginertia="0.1348 0.1348 0.02"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.07"/>
        <!-- shank 0.0465 M, 0.246 H = 0.430 m, centre of mass 0.433 L, radius of gyration 0.302 L -->
        <body name="shank_left" pos="0 0 -0.429">
          <joint name="knee_left" type="hinge" axis="0 1 0" range="0 2.6"/>
          <inertial pos="0 0 -0.186" mass="3.255" diaginertia="0.0548 0.0548 0.005"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.05"/>
          <!-- foot 0.0145 M, 0.266 m long, ankle 0.069 m above the sole and 0.05 m in front of the heel -->
          <body name="foot_left" pos="0 0 -0.40">
            <joint name="ankle_pitch_left" type="hinge" axis="0 1 0" range="-0.8 0.6"/>
            <joint name="ankle_roll_left" type="hinge" axis="1 0 0" range="-0.4 0.4"/>
            <inertial pos="0.083 0 -0.035" mass="1.015" diaginertia="0.001 0.0045 0.005"/>
            <geom type="box" pos="0.083 0 -0.0345" size="0.133 0.045 0.0345"/>
            <site name="heel_in_left" pos="-0.05 -0.045 -0.069"/>
            <site name="heel_out_left" pos="-0.05 0.045 -0.069"/>
            <site name="toe_in_left" pos="0.216 -0.045 -0.069"/>
            <site name="ball_left" pos="0.15 0 -0.04"/>
            <site name="toe_left" pos="0.216 0 -0.069"/>
            <site name="heel_left" pos="-0.05 0 -0.069"/>
            <site name="toe_out_left" pos="0.216 0.045 -0.069"/>
          </body>
        </body>
      </body>
      <body name="thigh_right" pos="0 -0.1 -0.1">
        <joint name="hip_right" type="ball" range="0 2.2"/>
        <inertial pos="0 0 -0.186" mass="7.0" diaginertia="0.1348 0.1348 0.02"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.07"/>
        <body name="shank_right" pos="0 0 -0.429">
          <joint name="knee_right" type="hinge" axis="0 1 0" range="0 2.6"/>
          <inertial pos="0 0 -0.186" mass="3.255" diaginertia="0.0548 0.0548 0.005"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.05"/>
          <body name="foot_right" pos="0 0 -0.40">
            <joint name="ankle_pitch_right" type="hinge" axis="0 1 0" range="-0.8 0.6"/>
            <joint name="ankle_roll_right" type="hinge" axis="1 0 0" range="-0.4 0.4"/>
            <inertial pos="0.083 0 -0.035" mass="1.015" diaginertia="0.001 0.0045 0.005"/>
            <geom type="box" pos="0.083 0 -0.0345" size="0.133 0.045 0.0345"/>
            <site name="heel_in_right" pos="-0.05 0.045 -0.069"/>
            <site name="heel_out_right" pos="-0.05 -0.045 -0.069"/>
            <site name="toe_in_right" pos="0.216 0.045 -0.069"/>
            <site name="ball_right" pos="0.15 0 -0.04"/>
            <site name="toe_right" pos="0.216 0 -0.069"/>
            <site name="heel_right" pos="-0.05 0 -0.069"/>
            <site name="toe_out_right" pos="0.216 -0.045 -0.069"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="lumbar"/><motor joint="neck"/>
    <motor joint="shoulder_left"/><motor joint="elbow_left"/>
    <motor joint="shoulder_right"/><motor joint="elbow_right"/>
    <motor joint="hip_left"/><motor joint="knee_left"/>
    <motor joint="ankle_pitch_left"/><motor joint="ankle_roll_left"/>
    <motor joint="hip_right"/><motor joint="knee_right"/>
    <motor joint="ankle_pitch_right"/><motor joint="ankle_roll_right"/>
  </actuator>
</mujoco>
