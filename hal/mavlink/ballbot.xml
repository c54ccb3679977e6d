<?xml version="1.0"?>
<!--
  The HAL dialect: the contract between the ballbot autopilot (on the companion computer) and the
  microcontroller that owns the IMU, the trackball and the three stepper drivers.

  Framing is MAVLink 2. The firmware generates its C headers from this file with pymavlink's
  mavgen (language C, wire protocol 2.0); common.xml, standard.xml and minimal.xml (the standard
  MAVLink definitions, MIT licensed, as shipped with the mavlink crate) sit beside it.

  Timing: the microcontroller sends one BALLBOT_SENSOR every IMU sample (5 ms). The autopilot
  answers each one with a BALLBOT_MOTOR carrying the same time_usec. The microcontroller applies
  a motor command at its next IMU sample (one sample of transport delay) and keeps the last
  command while none arrives, up to its own timeout, after which it stops the motors.

  Conventions: planes are named by the ball position they move: the x plane is the xz-plane
  (ball position x, body tilt about the y axis), the y plane is the yz-plane (ball position y,
  tilt about the x axis). A tilt is positive when the top of the body leans toward the positive
  position axis, and a tilt rate is the derivative of that tilt.
-->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>42</dialect>
  <enums>
    <enum name="BALLBOT_SENSOR_STATUS" bitmask="true">
      <description>State flags the microcontroller reports with each sensor frame.</description>
      <entry value="1" name="BALLBOT_SENSOR_STATUS_IMU_OK">
        <description>The IMU sample is fresh and valid.</description>
      </entry>
      <entry value="2" name="BALLBOT_SENSOR_STATUS_TRACKBALL_OK">
        <description>The trackball counts are valid.</description>
      </entry>
      <entry value="4" name="BALLBOT_SENSOR_STATUS_MOTORS_ENABLED">
        <description>The stepper drivers are powered.</description>
      </entry>
      <entry value="8" name="BALLBOT_SENSOR_STATUS_HELD">
        <description>Simulation only: the body is held upright by the simulated hand (until motors are enabled).</description>
      </entry>
      <entry value="16" name="BALLBOT_SENSOR_STATUS_FALLEN">
        <description>Simulation only: the body has fallen over; the simulation has stopped.</description>
      </entry>
      <entry value="32" name="BALLBOT_SENSOR_STATUS_MOTOR_TIMEOUT">
        <description>No motor command arrived within the microcontroller's timeout; motors were stopped.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="42000" name="BALLBOT_SENSOR">
      <description>One IMU sample with the trackball counts, sent every 5 ms. Its arrival drives the autopilot's control tick.</description>
      <field type="uint64_t" name="time_usec" units="us">Time of the IMU sample since the microcontroller booted.</field>
      <field type="float" name="tilt_x" units="rad">Body tilt in the x plane (xz-plane, about the y axis), positive with the top toward +x.</field>
      <field type="float" name="tilt_y" units="rad">Body tilt in the y plane (yz-plane, about the x axis), positive with the top toward +y.</field>
      <field type="float" name="tilt_rate_x" units="rad/s">Rate of tilt_x (gyro).</field>
      <field type="float" name="tilt_rate_y" units="rad/s">Rate of tilt_y (gyro).</field>
      <field type="float" name="yaw_rate" units="rad/s">Body yaw rate about the vertical axis (gyro).</field>
      <field type="int32_t" name="trackball_x">Cumulative trackball count along x (wrapping): ball surface motion relative to the body, 400 counts per inch unless configured otherwise, positive when the ball surface moves toward +x relative to the body.</field>
      <field type="int32_t" name="trackball_y">Cumulative trackball count along y (wrapping), as trackball_x.</field>
      <field type="uint16_t" name="status" enum="BALLBOT_SENSOR_STATUS" display="bitmask">Status flags.</field>
    </message>
    <message id="42001" name="BALLBOT_MOTOR">
      <description>Step rates for the three stepper motors, answering the sensor frame with the same time_usec.</description>
      <field type="uint64_t" name="time_usec" units="us">time_usec of the sensor frame this command answers.</field>
      <field type="float[3]" name="step_rate">Commanded speed of motors 1, 2 and 3 in steps per second (800 steps per revolution at microstepping 4); motor 1 is the one the paper's distribution matrix lists first.</field>
      <field type="uint8_t" name="enable">1 to power the stepper drivers, 0 to switch them off (the wheels then turn freely).</field>
    </message>
  </messages>
</mavlink>
